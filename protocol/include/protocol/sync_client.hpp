// protocol/sync_client.hpp — a small blocking client over POSIX sockets (TCP
// or Unix), for tests, benchmarks and scripts. The real client library
// (client/) is a later issue; this one only frames, sends and receives.
//
// Thread affinity: one thread at a time per SyncClient. Move-only; the socket
// closes in the destructor.
#pragma once

#include <protocol/frame.hpp>
#include <protocol/messages.hpp>

#include <chrono>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <variant>

namespace protocol {

// I/O failures (connect refused, peer closed, timeout). Protocol-level
// refusals arrive as ProtocolError values instead.
class ClientError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class SyncClient {
 public:
  // "HOST:PORT" (TCP) or "unix:PATH". Throws ClientError.
  static SyncClient connect(const std::string& address, int timeout_ms = 5000);
  static SyncClient connect_tcp(const std::string& host, int port, int timeout_ms = 5000);
  static SyncClient connect_unix(const std::string& path);

  SyncClient() = default;
  ~SyncClient();
  SyncClient(SyncClient&& other) noexcept;
  SyncClient& operator=(SyncClient&& other) noexcept;
  SyncClient(const SyncClient&) = delete;
  SyncClient& operator=(const SyncClient&) = delete;
  explicit operator bool() const { return fd_ >= 0; }
  int fd() const { return fd_; }

  // Raw bytes (hostile tests send anything). Throws ClientError.
  void send_bytes(std::span<const uint8_t> bytes);
  // A frame; after a Hello that agreed on an older version, its header is
  // re-stamped with that version.
  void send(const std::vector<uint8_t>& frame);
  // Next frame; throws ClientError on timeout, EOF or a framing error from the
  // peer's bytes.
  Frame receive(int timeout_ms = 30000);
  // Like receive(), but a timeout is not an error: nullopt when no complete
  // frame arrived within timeout_ms (0 = only what is already buffered or
  // readable now). Lets callers wait in slices (cancellation, deadlines,
  // pipelined requests). Throws ClientError on EOF or a framing error.
  std::optional<Frame> try_receive(int timeout_ms);
  // True if the peer closed the connection within timeout_ms (reads and
  // discards what arrives before that).
  bool wait_closed(int timeout_ms);
  void shutdown_write();
  void close();

  uint64_t next_id() { return ++last_id_; }

  // Hello -> Welcome. Returns the welcome or the server's error.
  std::variant<Welcome, ProtocolError> hello(const std::string& token = {}, const std::string& name = "sync-client",
                                             uint16_t min_version = kMinProtocolVersion,
                                             uint16_t max_version = kProtocolVersion);
  // The version the last successful hello agreed on (0 before).
  uint16_t protocol_version() const { return version_; }
  // One request, one answer (waits for the frame with this request's id;
  // frames for other ids are an error here: use send/receive for pipelining).
  std::variant<RenderResult, ProtocolError> render(const RenderRequest& request, int timeout_ms = 60000);
  std::variant<SceneInfo, ProtocolError> scene_info(int timeout_ms = 30000);
  std::variant<Stats, ProtocolError> stats(int timeout_ms = 30000);
  std::variant<PointQueryResult, ProtocolError> point_query(const PointQuery& query, int timeout_ms = 60000);
  // A model-wide clearance analysis: on_progress sees every progress frame
  // (return false to send Cancel; the server then answers with the partial
  // result, cancelled = true). idle_timeout_ms bounds the wait for each frame,
  // not the whole analysis.
  std::variant<ClearanceResult, ProtocolError> clearance(
      const ClearanceRequest& request, const std::function<bool(const ClearanceProgress&)>& on_progress = {},
      int idle_timeout_ms = 120000);

  // Decoding limits for what the server sends (large images allowed).
  Limits limits;

 private:
  explicit SyncClient(int fd) : fd_(fd), decoder_(frame_limits()) {}
  static FrameLimits frame_limits();
  Frame expect(uint64_t id, int timeout_ms);
  int fd_ = -1;
  uint64_t last_id_ = 0;
  uint16_t version_ = 0;
  FrameDecoder decoder_{frame_limits()};
};

// Decodes an answer frame as T, mapping an Error frame to its ProtocolError.
template <class T, class Fn>
std::variant<T, ProtocolError> answer_as(const Frame& f, Fn decode, const Limits& limits) {
  if (f.type() == MessageType::Error) {
    auto e = decode_error(f, limits);
    return e.ok() ? e.value() : e.error();
  }
  auto d = decode(f, limits);
  if (!d.ok()) return d.error();
  return std::move(d.value());
}

}  // namespace protocol
