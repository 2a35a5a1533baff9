// protocol/version.hpp — wire protocol version (docs/architecture.md §7). The framing and
// messages arrive with the protocol issue; the version constant is fixed here
// so that every component reports the same one.
#pragma once
#include <cstdint>

namespace protocol {
// Version 2 adds the blob table (frame.hpp) for the per-pixel truth outputs
// and the clearance messages; a version-1 peer is still served: the server
// negotiates the highest version both speak and writes its answers' headers
// in it.
inline constexpr uint16_t kProtocolVersion = 2;
inline constexpr uint16_t kMinProtocolVersion = 1;
const char* version_string();
}  // namespace protocol
