// protocol/version.hpp — wire protocol version (docs/architecture.md §7). The framing and
// messages arrive with the protocol issue; the version constant is fixed here
// so that every component reports the same one.
#pragma once
#include <cstdint>

namespace protocol {
inline constexpr uint16_t kProtocolVersion = 1;
const char* version_string();
}  // namespace protocol
