// client/version.hpp — the client library (DESIGN §1). The protocol client,
// ssdf-client and the viewer arrive with the clients issue.
#pragma once
namespace client {
const char* build_info();
}  // namespace client
