#include <protocol/version.hpp>
namespace protocol {
const char* version_string() { return "ssdf-protocol/1"; }
}  // namespace protocol
