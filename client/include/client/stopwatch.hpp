// client/stopwatch.hpp — the client's millisecond clock (timeouts, round
// trips, the CLI's frame times). The client links no renderer library, so it
// keeps its own twin of ssdf/stopwatch.hpp.
#pragma once

#include <chrono>

namespace client {

using Clock = std::chrono::steady_clock;

// Milliseconds elapsed since t0.
inline double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

}  // namespace client
