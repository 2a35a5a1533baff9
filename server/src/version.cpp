#include <server/version.hpp>
namespace server {
const char* build_info() { return "ssdfd (protocol issue pending)"; }
}  // namespace server
