// Blocking POSIX-socket client (see sync_client.hpp).
#include <protocol/sync_client.hpp>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace protocol {

namespace {
using Clock = std::chrono::steady_clock;
std::string sys_error(const std::string& what) { return what + ": " + std::strerror(errno); }
}  // namespace

FrameLimits SyncClient::frame_limits() {
  FrameLimits l;
  l.max_payload_bytes = 64u << 20;
  l.max_frame_bytes = uint64_t(1) << 31;  // 4096^2 x (4 + 4 + PNG) fits
  l.accept_blobs = true;
  return l;
}

SyncClient SyncClient::connect(const std::string& address, int timeout_ms) {
  if (address.rfind("unix:", 0) == 0) return connect_unix(address.substr(5));
  const size_t colon = address.rfind(':');
  if (colon == std::string::npos || colon + 1 >= address.size())
    throw ClientError("address \"" + address + "\": expected HOST:PORT or unix:PATH");
  std::string host = address.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  int port = 0;
  try {
    port = std::stoi(address.substr(colon + 1));
  } catch (...) {
    throw ClientError("address \"" + address + "\": bad port");
  }
  return connect_tcp(host, port, timeout_ms);
}

SyncClient SyncClient::connect_tcp(const std::string& host, int port, int timeout_ms) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  const std::string service = std::to_string(port);
  if (int rc = getaddrinfo(host.c_str(), service.c_str(), &hints, &res); rc != 0)
    throw ClientError("resolve " + host + ": " + gai_strerror(rc));
  std::string last = "no address";
  for (addrinfo* ai = res; ai; ai = ai->ai_next) {
    int fd = ::socket(ai->ai_family, ai->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, ai->ai_protocol);
    if (fd < 0) continue;
    int rc = ::connect(fd, ai->ai_addr, ai->ai_addrlen);
    if (rc < 0 && errno == EINPROGRESS) {
      pollfd p{fd, POLLOUT, 0};
      rc = ::poll(&p, 1, timeout_ms);
      int soerr = 0;
      socklen_t len = sizeof soerr;
      if (rc == 1 && getsockopt(fd, SOL_SOCKET, SO_ERROR, &soerr, &len) == 0 && soerr == 0) rc = 0;
      else {
        errno = rc == 0 ? ETIMEDOUT : soerr;
        rc = -1;
      }
    }
    if (rc == 0) {
      freeaddrinfo(res);
      ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
      int one = 1;
      ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      return SyncClient(fd);
    }
    last = sys_error("connect " + host + ":" + service);
    ::close(fd);
  }
  freeaddrinfo(res);
  throw ClientError(last);
}

SyncClient SyncClient::connect_unix(const std::string& path) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.size() >= sizeof addr.sun_path) throw ClientError("unix socket path too long: " + path);
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) throw ClientError(sys_error("socket"));
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) {
    std::string e = sys_error("connect unix:" + path);
    ::close(fd);
    throw ClientError(e);
  }
  return SyncClient(fd);
}

SyncClient::~SyncClient() { close(); }

SyncClient::SyncClient(SyncClient&& o) noexcept
    : limits(o.limits), fd_(o.fd_), last_id_(o.last_id_), version_(o.version_), decoder_(std::move(o.decoder_)) {
  o.fd_ = -1;
}

SyncClient& SyncClient::operator=(SyncClient&& o) noexcept {
  if (this != &o) {
    close();
    limits = o.limits;
    fd_ = o.fd_;
    last_id_ = o.last_id_;
    version_ = o.version_;
    decoder_ = std::move(o.decoder_);
    o.fd_ = -1;
  }
  return *this;
}

void SyncClient::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

void SyncClient::shutdown_write() {
  if (fd_ >= 0) ::shutdown(fd_, SHUT_WR);
}

void SyncClient::send_bytes(std::span<const uint8_t> bytes) {
  if (fd_ < 0) throw ClientError("send on a closed client");
  size_t at = 0;
  while (at < bytes.size()) {
    ssize_t n = ::send(fd_, bytes.data() + at, bytes.size() - at, MSG_NOSIGNAL);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw ClientError(sys_error("send"));
    }
    at += size_t(n);
  }
}

Frame SyncClient::receive(int timeout_ms) {
  if (auto f = try_receive(timeout_ms)) return std::move(*f);
  throw ClientError("receive: timed out after " + std::to_string(timeout_ms) + " ms");
}

std::optional<Frame> SyncClient::try_receive(int timeout_ms) {
  if (fd_ < 0) throw ClientError("receive on a closed client");
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  std::vector<uint8_t> buf(64 << 10);
  for (bool first = true;; first = false) {
    if (auto f = decoder_.next()) return f;
    if (decoder_.error()) throw ClientError("bad frame from server: " + decoder_.error()->message);
    const int left = int(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count());
    if (left <= 0 && !first) return std::nullopt;
    pollfd p{fd_, POLLIN, 0};
    int rc = ::poll(&p, 1, left > 0 ? left : 0);
    if (rc < 0 && errno == EINTR) continue;
    if (rc < 0) throw ClientError(sys_error("poll"));
    if (rc == 0) {
      if (left <= 0) return std::nullopt;
      continue;
    }
    ssize_t n = ::recv(fd_, buf.data(), buf.size(), 0);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw ClientError(sys_error("recv"));
    if (n == 0)
      throw ClientError(decoder_.buffered() ? "receive: server closed the connection inside a frame"
                                            : "receive: server closed the connection");
    decoder_.feed(std::span<const uint8_t>(buf.data(), size_t(n)));
  }
}

bool SyncClient::wait_closed(int timeout_ms) {
  if (fd_ < 0) return true;
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  uint8_t buf[4096];
  for (;;) {
    const int left = int(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count());
    if (left <= 0) return false;
    pollfd p{fd_, POLLIN, 0};
    int rc = ::poll(&p, 1, left);
    if (rc < 0 && errno == EINTR) continue;
    if (rc <= 0) return false;
    ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
    if (n == 0 || (n < 0 && errno != EINTR && errno != EAGAIN)) return true;
  }
}

Frame SyncClient::expect(uint64_t id, int timeout_ms) {
  Frame f = receive(timeout_ms);
  // A refusal of the connection itself (session limit, framing) carries
  // request id 0: it is this call's answer, with the server's message.
  if (f.type() == MessageType::Error && f.request_id() == 0) return f;
  if (f.request_id() != id)
    throw ClientError("expected the answer to request " + std::to_string(id) + ", got a " + to_string(f.type()) +
                      " for request " + std::to_string(f.request_id()));
  return f;
}

std::variant<Welcome, ProtocolError> SyncClient::hello(const std::string& token, const std::string& name,
                                                       uint16_t min_version, uint16_t max_version) {
  const uint64_t id = next_id();
  send(encode(id, Hello{min_version, max_version, token, name}));
  auto w = answer_as<Welcome>(expect(id, 30000), decode_welcome, limits);
  if (w.index() == 0) version_ = std::get<0>(w).version;
  return w;
}

void SyncClient::send(const std::vector<uint8_t>& frame) {
  if (version_ == 0 || version_ >= kProtocolVersion || frame.size() < kHeaderSize) return send_bytes(frame);
  std::vector<uint8_t> stamped = frame;
  set_frame_version(stamped, version_);
  send_bytes(stamped);
}

std::variant<RenderResult, ProtocolError> SyncClient::render(const RenderRequest& request, int timeout_ms) {
  const uint64_t id = next_id();
  send(encode(id, request));
  return answer_as<RenderResult>(expect(id, timeout_ms), decode_render_result, limits);
}

std::variant<SceneInfo, ProtocolError> SyncClient::scene_info(int timeout_ms) {
  const uint64_t id = next_id();
  send(encode(id, SceneInfoRequest{}));
  return answer_as<SceneInfo>(expect(id, timeout_ms), decode_scene_info, limits);
}

std::variant<Stats, ProtocolError> SyncClient::stats(int timeout_ms) {
  const uint64_t id = next_id();
  send(encode(id, StatsRequest{}));
  return answer_as<Stats>(expect(id, timeout_ms), decode_stats, limits);
}

std::variant<PointQueryResult, ProtocolError> SyncClient::point_query(const PointQuery& query, int timeout_ms) {
  const uint64_t id = next_id();
  send(encode(id, query));
  return answer_as<PointQueryResult>(expect(id, timeout_ms), decode_point_query_result, limits);
}

std::variant<ClearanceResult, ProtocolError> SyncClient::clearance(
    const ClearanceRequest& request, const std::function<bool(const ClearanceProgress&)>& on_progress,
    int idle_timeout_ms) {
  const uint64_t id = next_id();
  send(encode(id, request));
  bool cancel_sent = false;
  for (;;) {
    Frame f = expect(id, idle_timeout_ms);  // progress frames keep it alive
    if (f.type() != MessageType::ClearanceProgress)
      return answer_as<ClearanceResult>(f, decode_clearance_result, limits);
    auto p = decode_clearance_progress(f, limits);
    if (!p.ok()) return p.error();
    if (on_progress && !on_progress(p.value()) && !cancel_sent) {
      send(encode(next_id(), Cancel{id}));
      cancel_sent = true;
      // The CancelResult arrives with its own id before or after the final
      // answer: skip it below.
    }
    while (cancel_sent) {
      std::optional<Frame> g = try_receive(0);
      if (!g) break;
      if (g->type() == MessageType::CancelResult) continue;
      if (g->request_id() != id)
        throw ClientError("expected the answer to request " + std::to_string(id) + ", got a " +
                          to_string(g->type()) + " for request " + std::to_string(g->request_id()));
      if (g->type() != MessageType::ClearanceProgress)
        return answer_as<ClearanceResult>(*g, decode_clearance_result, limits);
    }
  }
}

}  // namespace protocol
