// server/version.hpp — the ssdfd server library (DESIGN §1, §7). Sessions,
// auth, limits and the render queue arrive with the server issue.
#pragma once
namespace server {
const char* build_info();
}  // namespace server
