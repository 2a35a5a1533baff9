// vgr/src/stopwatch.hpp — the one millisecond clock of vgr's stats (internal):
// every *_ms figure in FrameStats and stats.json is measured with it.
#pragma once

#include <chrono>

namespace vgr {

using Clock = std::chrono::steady_clock;

inline double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

}  // namespace vgr
