// vgr/src/stopwatch.hpp — vgr's stats use the renderer's one millisecond clock
// (ssdf/stopwatch.hpp): every *_ms figure in FrameStats and stats.json.
#pragma once

#include <ssdf/stopwatch.hpp>

namespace vgr {

using ssdf::Clock;
using ssdf::ms_since;

}  // namespace vgr
