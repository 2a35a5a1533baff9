// ssdf/stopwatch.hpp — the millisecond clock of every *_ms figure the renderer
// reports (kernel and A-buffer stats, vgr's FrameStats and stats.json, the
// references' timings, the benchmarks): one steady clock, one conversion.
#pragma once

#include <chrono>

namespace ssdf {

using Clock = std::chrono::steady_clock;

// Milliseconds elapsed since t0.
inline double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

}  // namespace ssdf
