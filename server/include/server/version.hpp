// server/version.hpp — build identification of the ssdfd server library.
#pragma once
namespace server {
const char* build_info();  // "ssdfd 0.1 (ssdf-protocol/1)"
}  // namespace server
