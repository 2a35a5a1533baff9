#include <client/version.hpp>
namespace client {
const char* build_info() { return "ssdf-client library (clients issue pending)"; }
}  // namespace client
