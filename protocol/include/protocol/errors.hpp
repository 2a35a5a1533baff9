// protocol/errors.hpp — error codes carried by Error frames (docs/architecture.md §7) and
// returned by the decoders. Values are part of the wire format: append only.
#pragma once

#include <cstdint>
#include <string>

namespace protocol {

enum class ErrorCode : uint16_t {
  None = 0,
  BadMagic = 1,          // header magic is not "SSDF"
  VersionMismatch = 2,   // header version or Hello range does not include ours
  FrameTooLarge = 3,     // a length exceeds the receiver's limits (checked before allocation)
  Truncated = 4,         // stream ended inside a frame
  VerifierFailed = 5,    // payload is not a valid FlatBuffer of the header's type
  InvalidValue = 6,      // well-formed but out of range (NaN camera, resolution 0, ...)
  UnknownMessage = 7,    // unknown message type, or an answer type sent as a request
  UnknownObject = 8,     // an object id the scene does not have
  Unauthenticated = 9,   // request before a successful Hello
  BadToken = 10,         // Hello with the wrong token
  Unsupported = 11,      // valid request the renderer cannot serve yet
  Superseded = 12,       // a newer render of the same session replaced this queued one
  Cancelled = 13,        // cancelled by the client
  DeadlineExceeded = 14, // could not start before its deadline
  QueueFull = 15,        // per-session or global queue limit
  TooManySessions = 16,  // --max-sessions reached
  ShuttingDown = 17,     // server is draining (SIGTERM/SIGINT)
  Internal = 18,         // renderer failure (message says what)
  BadFlags = 19,         // unknown header flags / reserved bits set
  DuplicateRequestId = 20,
  NotFound = 21,         // cancel of a request id that is not pending
  DataError = 22,        // the server's scene package is damaged (a chunk file missing or corrupt; the message names it)
};

const char* to_string(ErrorCode code);

// A typed error: what decoders return and Error frames carry.
struct ProtocolError {
  ErrorCode code = ErrorCode::None;
  std::string message;
};

}  // namespace protocol
