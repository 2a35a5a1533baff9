// client/client.hpp — the SSDF client library (docs/architecture.md §7, §9): connect over
// TCP ("HOST:PORT") or a Unix socket ("unix:PATH"), Hello/Welcome handshake
// with the auth token, synchronous requests with deadlines and cancellation,
// a small asynchronous interface (submit / poll / cancel) for the viewer, and
// results as typed images.
//
// Built on protocol::SyncClient (framing, encode/decode, verification): this
// library adds request bookkeeping, never a second socket layer. It speaks
// protocol only; it does not link vgr, ssdf or server (docs/architecture.md §1).
//
// Thread affinity: one thread at a time per Client (a CancelToken may be set
// from any thread). Move-only.
#pragma once

#include <protocol/messages.hpp>
#include <protocol/sync_client.hpp>

#include <atomic>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

namespace client {

// Every failure of the library. kind() says which stage failed; code() is the
// server's protocol error code when the server refused (kind Server/Auth).
class Error : public std::runtime_error {
 public:
  enum class Kind { Usage, Connect, Auth, Io, Server, Timeout, Cancelled };
  Error(Kind kind, const std::string& message, protocol::ErrorCode code = protocol::ErrorCode::None)
      : std::runtime_error(message), kind_(kind), code_(code) {}
  Kind kind() const { return kind_; }
  protocol::ErrorCode code() const { return code_; }

 private:
  Kind kind_;
  protocol::ErrorCode code_;
};

// Reads a token file the way ssdfd does (trailing whitespace/newlines
// trimmed). Throws Error(Usage) naming the file if unreadable or empty.
std::string read_token_file(const std::filesystem::path& path);

struct ConnectOptions {
  std::string address = "127.0.0.1:7450";  // HOST:PORT or unix:PATH
  std::string token;                       // "" when the server runs without one
  std::string client_name = "ssdf-client";
  int timeout_ms = 5000;                   // connect + handshake
  // Failover (docs/architecture.md §7): when the connection is lost, or a
  // draining server answers ShuttingDown, a synchronous call reconnects —
  // to the address it was on, then to the others of `address` +
  // `fallback_addresses` in turn — replays the session's scene state
  // (animation time, object transforms) on the new session and sends the
  // request again, up to reconnect_attempts times per call (0 = never; a
  // lost connection is then Error(Io)). Every request is idempotent in a
  // given scene state, so a request whose answer was lost may be sent twice.
  // A refinement series restarts on the new session (refined = false).
  int reconnect_attempts = 0;
  int reconnect_backoff_ms = 100;          // before the 2nd attempt; doubles, at most 2000
  std::vector<std::string> fallback_addresses;
  // Told after each reconnect (recover()): the reason and the new address.
  std::function<void(const std::string& reason, const std::string& address)> on_reconnect;
};

// "a,b,c" -> {"a","b","c"} (empty items dropped): ssdf-client's --server list.
std::vector<std::string> split_addresses(const std::string& list);

// An H x W image, row 0 = top (docs/architecture.md §9).
template <class T>
struct Image {
  int width = 0, height = 0;
  std::vector<T> pixels;                   // width*height, row-major
  bool empty() const { return pixels.empty(); }
  const T& at(int x, int y) const { return pixels[size_t(y) * size_t(width) + size_t(x)]; }
};
using DistanceImage = Image<float>;        // metres; +inf clear; NaN no surface / not in the query set
using IdImage = Image<uint32_t>;           // nearest other object, 0 = none

struct PngImage {
  int width = 0, height = 0;               // height includes the legend rows below the image
  std::vector<uint8_t> bytes;              // the PNG file, as the server encoded it
};

struct RenderOutput {
  DistanceImage distance;                  // if requested (protocol::kOutDistance)
  IdImage nearest_id;                      // if requested (kOutNearestId)
  PngImage color;                          // if requested (kOutColor)
  // The per-pixel truth of the view (protocol version 2, docs/architecture.md §10):
  IdImage visible_id;                      // A(x), 0 = no surface (kOutVisibleId)
  DistanceImage depth;                     // linear view depth of p(x), +inf none (kOutDepth)
  Image<protocol::Vec3> witness;           // world point on n(x), NaN where d is not finite (kOutWitness)
  DistanceImage error_bound;               // how far above the truth d(x) may be (kOutErrorBound)
  float error_bound_m = -1.0f;             // over the image's finite pixels; -1 = not stated
  std::string stats_json;                  // the server's stats.json (docs/architecture.md §9)
  bool complete = true;                    // every relevant chunk was drawn
  bool refined = false;                    // accumulated onto the session's previous frames
  int frames_accumulated = 0;
  uint64_t accumulated_samples = 0;
  double queue_ms = 0, render_ms = 0;      // server side
  double round_trip_ms = 0;                // send to last byte received, client side
};

// Shared flag: cancel() from any thread makes the call waiting on it send a
// Cancel request and throw Error(Cancelled).
class CancelToken {
 public:
  CancelToken() : flag_(std::make_shared<std::atomic<bool>>(false)) {}
  void cancel() const { flag_->store(true); }
  bool cancelled() const { return flag_->load(); }

 private:
  std::shared_ptr<std::atomic<bool>> flag_;
};

struct CallOptions {
  int timeout_ms = 300000;                 // local deadline for the answer; on expiry: Cancel + Error(Timeout)
  std::optional<CancelToken> cancel;       // checked every poll_ms while waiting
  int poll_ms = 20;
};

// One answer of an asynchronous request (submit_render / poll).
struct AsyncAnswer {
  uint64_t request_id = 0;
  std::variant<RenderOutput, Error> result;
  bool ok() const { return result.index() == 0; }
};

class Client {
 public:
  // Connects and says Hello, to `address` or else, in order, to each of
  // `fallback_addresses`. Throws Error(Connect) naming the address
  // ("cannot connect to 127.0.0.1:7450: connection refused"), Error(Auth) for
  // a refused token, Error(Server) for a version mismatch or other refusal.
  static Client connect(const ConnectOptions& options);

  Client() = default;
  Client(Client&&) noexcept = default;
  Client& operator=(Client&&) noexcept = default;
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;
  explicit operator bool() const { return bool(sock_); }

  // Drops the connection (and every outstanding request) and connects again
  // with the same options, to the address it was on. The session's scene
  // state is not replayed (recover() does that).
  void reconnect();
  // What a call does on a lost connection: reconnects (trying the addresses
  // in turn, with back-off, up to reconnect_attempts times) and replays the
  // scene state this client set. Throws the last Error if no server took it.
  void recover();

  const protocol::Welcome& welcome() const { return welcome_; }
  const ConnectOptions& options() const { return options_; }
  // The address of the current connection (address or a fallback).
  const std::string& connected_address() const { return addresses_[current_]; }
  // How many times a call reconnected (recover()) so far.
  uint64_t reconnects() const { return reconnects_; }

  protocol::SceneInfo scene_info(const CallOptions& call = {});
  protocol::Stats stats(const CallOptions& call = {});
  // Throws Error(Server) with the server's message (InvalidValue: which field,
  // UnknownObject, QueueFull, ...), Error(Timeout), Error(Cancelled).
  RenderOutput render(const protocol::RenderRequest& request, const CallOptions& call = {});
  protocol::PointQueryResult point_query(const protocol::PointQuery& query, const CallOptions& call = {});
  // The model-wide clearance analysis (docs/architecture.md §10) in this
  // session's scene state. progress sees each progress frame; call.timeout_ms
  // bounds the wait for each frame, not the analysis. Cancelling (the token)
  // returns the partial result, cancelled = true.
  protocol::ClearanceResult clearance(const protocol::ClearanceRequest& request,
                                      const std::function<void(const protocol::ClearanceProgress&)>& progress = {},
                                      const CallOptions& call = {});
  // Scene state of this session (the server keeps it per session: other
  // clients never see it). Later renders and point queries use it.
  void set_animation_time(double time_s, const CallOptions& call = {});
  // matrix: column-major object -> world, affine and invertible.
  void set_object_transform(uint32_t object_id, const std::array<float, 16>& matrix, const CallOptions& call = {});
  // Back to the scene's own pose (rest transform or motion file).
  void reset_object_transform(uint32_t object_id, const CallOptions& call = {});

  // Asynchronous renders: submit returns the request id; a newer submit of the
  // same session supersedes a queued older one on the server (its answer is
  // Error Superseded). poll() returns the next answer, or nullopt when none
  // arrived within timeout_ms.
  uint64_t submit_render(const protocol::RenderRequest& request);
  std::optional<AsyncAnswer> poll(int timeout_ms);
  // Asks the server to cancel a submitted request; its answer still arrives
  // through poll() (Error Cancelled, or the result if it had finished).
  void cancel(uint64_t request_id);
  size_t outstanding() const { return outstanding_.size(); }

  // The underlying connection (tests send raw frames through it).
  protocol::SyncClient& connection() { return sock_; }

 private:
  protocol::Frame wait_for(uint64_t id, const CallOptions& call);
  std::optional<protocol::Frame> next_frame(int timeout_ms);
  void require_connected() const;
  void send_frame(const std::vector<uint8_t>& frame);
  void connect_to(size_t index);
  // Runs fn; when it fails because the connection was lost or the server is
  // draining, recover()s and runs it again (options_.reconnect_attempts).
  template <class Fn>
  auto with_recovery(Fn&& fn) -> decltype(fn());
  void ack_call(const std::vector<uint8_t>& frame, uint64_t id, const CallOptions& call, const std::string& what);
  void replay_state();

  ConnectOptions options_;
  std::vector<std::string> addresses_{std::string()};  // address, then the fallbacks
  size_t current_ = 0;
  uint64_t reconnects_ = 0;
  // The scene state this client set on its session (acknowledged), replayed
  // on a new session after a reconnect.
  std::optional<double> state_time_;
  std::map<uint32_t, std::array<float, 16>> state_transforms_;
  protocol::SyncClient sock_;
  protocol::Welcome welcome_;
  std::set<uint64_t> outstanding_;         // async renders not yet answered
  std::set<uint64_t> abandoned_;           // answers to drop (cancel requests, timed-out calls)
  std::deque<protocol::Frame> stash_;      // async answers that arrived during a sync call
};

// protocol::RenderResult -> typed images (throws Error(Io) on a size mismatch).
RenderOutput to_output(protocol::RenderResult&& result);

}  // namespace client
