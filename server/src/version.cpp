#include <server/version.hpp>

#include <protocol/version.hpp>

#include <string>

namespace server {
const char* build_info() {
  static const std::string s = std::string("ssdfd 0.1 (") + protocol::version_string() + ")";
  return s.c_str();
}
}  // namespace server
