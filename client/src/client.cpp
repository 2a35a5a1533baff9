// The client library (see client.hpp). Request bookkeeping over
// protocol::SyncClient: request ids, waiting in slices (deadline and
// cancellation checks), answers of other requests stashed for poll().
#include <client/client.hpp>
#include <client/stopwatch.hpp>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

namespace client {

namespace {

using client::Clock;  // client/stopwatch.hpp
using protocol::ErrorCode;
using protocol::MessageType;


// "connect 127.0.0.1:7450: Connection refused" -> "connection refused".
std::string os_reason(const std::string& what) {
  std::string r = what;
  if (auto p = r.rfind(": "); p != std::string::npos) r = r.substr(p + 2);
  if (!r.empty()) r[0] = char(std::tolower(static_cast<unsigned char>(r[0])));
  return r;
}

Error server_error(const protocol::ProtocolError& e, const std::string& what) {
  const Error::Kind kind = e.code == ErrorCode::BadToken || e.code == ErrorCode::Unauthenticated ? Error::Kind::Auth
                           : e.code == ErrorCode::Cancelled                                    ? Error::Kind::Cancelled
                           : e.code == ErrorCode::DeadlineExceeded                             ? Error::Kind::Timeout
                                                                                               : Error::Kind::Server;
  return Error(kind, what + ": server refused (" + protocol::to_string(e.code) + "): " + e.message, e.code);
}

template <class T, class Fn>
T decode_or_throw(const protocol::Frame& f, Fn decode, const protocol::Limits& limits, const std::string& what) {
  auto v = protocol::answer_as<T>(f, decode, limits);
  if (v.index() == 1) throw server_error(std::get<1>(v), what);
  return std::move(std::get<0>(v));
}

}  // namespace

std::string read_token_file(const std::filesystem::path& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error(Error::Kind::Usage, "--token-file " + path.string() + ": cannot read");
  std::stringstream ss;
  ss << f.rdbuf();
  std::string t = ss.str();
  while (!t.empty() && (t.back() == '\n' || t.back() == '\r' || t.back() == ' ' || t.back() == '\t')) t.pop_back();
  if (t.empty()) throw Error(Error::Kind::Usage, "--token-file " + path.string() + ": empty");
  return t;
}

std::vector<std::string> split_addresses(const std::string& list) {
  std::vector<std::string> out;
  size_t at = 0;
  while (at <= list.size()) {
    const size_t comma = std::min(list.find(',', at), list.size());
    std::string a = list.substr(at, comma - at);
    while (!a.empty() && std::isspace(static_cast<unsigned char>(a.front()))) a.erase(a.begin());
    while (!a.empty() && std::isspace(static_cast<unsigned char>(a.back()))) a.pop_back();
    if (!a.empty()) out.push_back(a);
    at = comma + 1;
  }
  return out;
}

namespace {
// A refusal at connect time that another server (or the same one later) may
// not give: try on.
bool worth_another_server(const Error& e) {
  return e.kind() == Error::Kind::Connect ||
         (e.kind() == Error::Kind::Server &&
          (e.code() == ErrorCode::ShuttingDown || e.code() == ErrorCode::TooManySessions)) ||
         (e.kind() == Error::Kind::Io);  // lost while replaying the scene state
}
}  // namespace

Client Client::connect(const ConnectOptions& options) {
  Client c;
  c.options_ = options;
  c.addresses_ = {options.address};
  for (const std::string& a : options.fallback_addresses)
    if (!a.empty() && std::find(c.addresses_.begin(), c.addresses_.end(), a) == c.addresses_.end())
      c.addresses_.push_back(a);
  // The first connection tries each address once, in order (reconnecting
  // with back-off is for a session that was lost, not for a wrong address).
  std::optional<Error> first;
  for (size_t i = 0; i < c.addresses_.size(); ++i) {
    try {
      c.connect_to(i);
      return c;
    } catch (const Error& e) {
      if (!worth_another_server(e)) throw;
      if (!first) first = e;
    }
  }
  if (c.addresses_.size() == 1) throw *first;
  throw Error(first->kind(),
              std::string(first->what()) + " (nor to any of the " + std::to_string(c.addresses_.size() - 1) +
                  " other servers)",
              first->code());
}

void Client::reconnect() { connect_to(current_); }

void Client::connect_to(size_t index) {
  sock_.close();
  outstanding_.clear();
  abandoned_.clear();
  stash_.clear();
  current_ = index;
  const std::string& address = addresses_[index];
  try {
    sock_ = protocol::SyncClient::connect(address, options_.timeout_ms);
  } catch (const protocol::ClientError& e) {
    throw Error(Error::Kind::Connect, "cannot connect to " + address + ": " + os_reason(e.what()));
  }
  std::variant<protocol::Welcome, protocol::ProtocolError> w;
  try {
    w = sock_.hello(options_.token, options_.client_name);
  } catch (const protocol::ClientError& e) {
    sock_.close();
    throw Error(Error::Kind::Connect, "handshake with " + address + " failed: " + e.what());
  }
  if (w.index() == 1) {
    sock_.close();
    const auto& e = std::get<1>(w);
    if (e.code == ErrorCode::BadToken)
      throw Error(Error::Kind::Auth,
                  "server " + address + " refused the token (" +
                      (options_.token.empty() ? std::string("none given; use --token-file") : "wrong token") + ")",
                  e.code);
    throw server_error(e, "handshake with " + address);
  }
  welcome_ = std::get<0>(w);
}

void Client::replay_state() {
  CallOptions call;
  call.timeout_ms = std::max(options_.timeout_ms, 30000);
  if (state_time_) {
    const uint64_t id = sock_.next_id();
    ack_call(protocol::encode(id, protocol::SetAnimationTime{*state_time_}), id, call, "replay animation time");
  }
  for (const auto& [object, m] : state_transforms_) {
    const uint64_t id = sock_.next_id();
    ack_call(protocol::encode(id, protocol::SetObjectTransform{object, m, false}), id, call,
             "replay transform of object " + std::to_string(object));
  }
}

void Client::recover() {
  const std::string was = addresses_[current_];
  const size_t first = current_;
  const int attempts = std::max(1, options_.reconnect_attempts);
  int backoff_ms = std::max(1, options_.reconnect_backoff_ms);
  std::optional<Error> last;
  for (int a = 0; a < attempts; ++a) {
    if (a > 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(backoff_ms));
      backoff_ms = std::min(2 * backoff_ms, 2000);
    }
    // The address it was on first (a proxy in front of replicas), then the others.
    for (size_t k = 0; k < addresses_.size(); ++k) {
      try {
        connect_to((first + k) % addresses_.size());
        replay_state();
        ++reconnects_;
        if (options_.on_reconnect) options_.on_reconnect("connection to " + was + " lost", connected_address());
        return;
      } catch (const Error& e) {
        if (!worth_another_server(e)) throw;
        last = e;
      }
    }
  }
  sock_.close();
  throw Error(last->kind(),
              std::string(last->what()) + " (gave up after " + std::to_string(attempts) + " reconnect attempt" +
                  (attempts == 1 ? "" : "s") + ")",
              last->code());
}

template <class Fn>
auto Client::with_recovery(Fn&& fn) -> decltype(fn()) {
  for (int attempt = 0;; ++attempt) {
    try {
      if (!sock_ && options_.reconnect_attempts > 0) recover();
      return fn();
    } catch (const Error& e) {
      const bool lost = e.kind() == Error::Kind::Io && !sock_;
      const bool draining = e.kind() == Error::Kind::Server && e.code() == ErrorCode::ShuttingDown;
      if (!(lost || draining) || attempt >= options_.reconnect_attempts) throw;
      recover();
    }
  }
}

void Client::require_connected() const {
  if (!sock_) throw Error(Error::Kind::Io, "not connected to " + connected_address() + " (call reconnect())");
}

void Client::send_frame(const std::vector<uint8_t>& frame) {
  try {
    sock_.send(frame);
  } catch (const protocol::ClientError& e) {
    sock_.close();
    throw Error(Error::Kind::Io, "connection to " + connected_address() + " lost: " + e.what());
  }
}

std::optional<protocol::Frame> Client::next_frame(int timeout_ms) {
  try {
    return sock_.try_receive(timeout_ms);
  } catch (const protocol::ClientError& e) {
    sock_.close();
    throw Error(Error::Kind::Io, "connection to " + connected_address() + " lost: " + e.what());
  }
}

protocol::Frame Client::wait_for(uint64_t id, const CallOptions& call) {
  const auto t0 = Clock::now();
  bool cancel_sent = false;
  for (;;) {
    if (!cancel_sent && call.cancel && call.cancel->cancelled()) {
      cancel(id);
      cancel_sent = true;
    }
    const double left = call.timeout_ms - ms_since(t0);
    if (left <= 0) {
      // Give the server a chance to drop the work; its late answer is ignored.
      if (!cancel_sent) cancel(id);
      abandoned_.insert(id);
      throw Error(Error::Kind::Timeout, "request " + std::to_string(id) + " to " + connected_address() +
                                            ": no answer within " + std::to_string(call.timeout_ms) + " ms");
    }
    std::optional<protocol::Frame> f = next_frame(int(std::min<double>(left, std::max(1, call.poll_ms))));
    if (!f) continue;
    const uint64_t rid = f->request_id();
    // After a cancel the answer is Error Cancelled, or the result if the
    // render had finished first: either way it is this call's answer.
    if (rid == id) return std::move(*f);
    if (abandoned_.erase(rid)) continue;
    if (outstanding_.count(rid)) {
      stash_.push_back(std::move(*f));
      continue;
    }
    throw Error(Error::Kind::Io, "unexpected " + std::string(protocol::to_string(f->type())) + " for request " +
                                     std::to_string(rid) + " from " + connected_address());
  }
}

void Client::ack_call(const std::vector<uint8_t>& frame, uint64_t id, const CallOptions& call, const std::string& what) {
  require_connected();
  send_frame(frame);
  decode_or_throw<protocol::Ack>(wait_for(id, call), protocol::decode_ack, sock_.limits, what);
}

protocol::SceneInfo Client::scene_info(const CallOptions& call) {
  return with_recovery([&] {
    require_connected();
    const uint64_t id = sock_.next_id();
    send_frame(protocol::encode(id, protocol::SceneInfoRequest{}));
    return decode_or_throw<protocol::SceneInfo>(wait_for(id, call), protocol::decode_scene_info, sock_.limits,
                                                "scene info");
  });
}

protocol::Stats Client::stats(const CallOptions& call) {
  return with_recovery([&] {
    require_connected();
    const uint64_t id = sock_.next_id();
    send_frame(protocol::encode(id, protocol::StatsRequest{}));
    return decode_or_throw<protocol::Stats>(wait_for(id, call), protocol::decode_stats, sock_.limits, "stats");
  });
}

RenderOutput to_output(protocol::RenderResult&& r) {
  RenderOutput o;
  const size_t n = size_t(r.width) * size_t(r.height);
  if ((r.outputs & protocol::kOutDistance) && r.distance.size() != n)
    throw Error(Error::Kind::Io, "render result: distance image has " + std::to_string(r.distance.size()) +
                                     " values for " + std::to_string(r.width) + "x" + std::to_string(r.height));
  if ((r.outputs & protocol::kOutNearestId) && r.nearest_id.size() != n)
    throw Error(Error::Kind::Io, "render result: nearest id image has " + std::to_string(r.nearest_id.size()) +
                                     " values for " + std::to_string(r.width) + "x" + std::to_string(r.height));
  if (r.outputs & protocol::kOutDistance) o.distance = {r.width, r.height, std::move(r.distance)};
  if (r.outputs & protocol::kOutNearestId) o.nearest_id = {r.width, r.height, std::move(r.nearest_id)};
  if (r.outputs & protocol::kOutColor) o.color = {r.width, r.color_height, std::move(r.color_png)};
  // The decoder checked every table plane's size against width x height.
  if (r.outputs & protocol::kOutVisibleId) o.visible_id = {r.width, r.height, std::move(r.visible_id)};
  if (r.outputs & protocol::kOutDepth) o.depth = {r.width, r.height, std::move(r.depth)};
  if (r.outputs & protocol::kOutWitness) {
    o.witness = {r.width, r.height, std::vector<protocol::Vec3>(n)};
    for (size_t i = 0; i < n; ++i) o.witness.pixels[i] = {r.witness[3 * i], r.witness[3 * i + 1], r.witness[3 * i + 2]};
  }
  if (r.outputs & protocol::kOutErrorBound) o.error_bound = {r.width, r.height, std::move(r.error_bound)};
  o.error_bound_m = r.error_bound_m;
  o.stats_json = std::move(r.stats_json);
  o.complete = r.complete;
  o.refined = r.refined;
  o.frames_accumulated = r.frames_accumulated;
  o.accumulated_samples = r.accumulated_samples;
  o.queue_ms = r.queue_ms;
  o.render_ms = r.render_ms;
  return o;
}

RenderOutput Client::render(const protocol::RenderRequest& request, const CallOptions& call) {
  return with_recovery([&] {
    require_connected();
    const auto t0 = Clock::now();
    const uint64_t id = sock_.next_id();
    send_frame(protocol::encode(id, request));
    RenderOutput o = to_output(decode_or_throw<protocol::RenderResult>(
        wait_for(id, call), protocol::decode_render_result, sock_.limits, "render"));
    o.round_trip_ms = ms_since(t0);
    return o;
  });
}

protocol::PointQueryResult Client::point_query(const protocol::PointQuery& query, const CallOptions& call) {
  protocol::PointQueryResult r = with_recovery([&] {
    require_connected();
    const uint64_t id = sock_.next_id();
    send_frame(protocol::encode(id, query));
    return decode_or_throw<protocol::PointQueryResult>(wait_for(id, call), protocol::decode_point_query_result,
                                                       sock_.limits, "point query");
  });
  if (r.distance.size() != query.points.size() || r.object_id.size() != query.points.size() ||
      r.closest.size() != query.points.size())
    throw Error(Error::Kind::Io, "point query: " + std::to_string(query.points.size()) + " points sent, " +
                                     std::to_string(r.distance.size()) + " answers received");
  return r;
}

protocol::ClearanceResult Client::clearance(const protocol::ClearanceRequest& request,
                                            const std::function<void(const protocol::ClearanceProgress&)>& progress,
                                            const CallOptions& call) {
  // After a reconnect the analysis starts again on the new session.
  return with_recovery([&] {
    require_connected();
    const uint64_t id = sock_.next_id();
    send_frame(protocol::encode(id, request));
    // Every frame gets the whole timeout (progress frames keep a long analysis
    // alive); after a cancel the server answers with the partial report.
    CallOptions each = call;
    for (;;) {
      protocol::Frame f = wait_for(id, each);
      if (each.cancel && each.cancel->cancelled()) each.cancel.reset();  // wait_for sent the Cancel
      if (f.type() == protocol::MessageType::ClearanceProgress) {
        auto p = protocol::decode_clearance_progress(f, sock_.limits);
        if (!p.ok()) throw server_error(p.error(), "clearance progress");
        if (progress) progress(p.value());
        continue;
      }
      return decode_or_throw<protocol::ClearanceResult>(f, protocol::decode_clearance_result, sock_.limits,
                                                        "clearance");
    }
  });
}

// The scene state is remembered once acknowledged, for replay_state().
void Client::set_animation_time(double time_s, const CallOptions& call) {
  with_recovery([&] {
    const uint64_t id = sock_.next_id();
    ack_call(protocol::encode(id, protocol::SetAnimationTime{time_s}), id, call, "set animation time");
  });
  state_time_ = time_s;
}

void Client::set_object_transform(uint32_t object_id, const std::array<float, 16>& matrix, const CallOptions& call) {
  with_recovery([&] {
    const uint64_t id = sock_.next_id();
    ack_call(protocol::encode(id, protocol::SetObjectTransform{object_id, matrix, false}), id, call,
             "set transform of object " + std::to_string(object_id));
  });
  state_transforms_[object_id] = matrix;
}

void Client::reset_object_transform(uint32_t object_id, const CallOptions& call) {
  with_recovery([&] {
    const uint64_t id = sock_.next_id();
    ack_call(protocol::encode(id, protocol::SetObjectTransform{object_id, {}, true}), id, call,
             "reset transform of object " + std::to_string(object_id));
  });
  state_transforms_.erase(object_id);
}

uint64_t Client::submit_render(const protocol::RenderRequest& request) {
  require_connected();
  const uint64_t id = sock_.next_id();
  send_frame(protocol::encode(id, request));
  outstanding_.insert(id);
  return id;
}

void Client::cancel(uint64_t request_id) {
  require_connected();
  const uint64_t id = sock_.next_id();
  abandoned_.insert(id);  // the CancelResult itself is of no interest
  send_frame(protocol::encode(id, protocol::Cancel{request_id}));
}

std::optional<AsyncAnswer> Client::poll(int timeout_ms) {
  require_connected();
  const auto t0 = Clock::now();
  for (;;) {
    std::optional<protocol::Frame> f;
    if (!stash_.empty()) {
      f = std::move(stash_.front());
      stash_.pop_front();
    } else {
      const double left = timeout_ms - ms_since(t0);
      f = next_frame(left > 0 ? int(left) : 0);
      if (!f) return std::nullopt;
    }
    const uint64_t rid = f->request_id();
    if (abandoned_.erase(rid)) continue;
    if (!outstanding_.erase(rid))
      throw Error(Error::Kind::Io, "unexpected " + std::string(protocol::to_string(f->type())) + " for request " +
                                       std::to_string(rid) + " from " + connected_address());
    AsyncAnswer a{rid, Error(Error::Kind::Io, "")};
    try {
      a.result = to_output(
          decode_or_throw<protocol::RenderResult>(*f, protocol::decode_render_result, sock_.limits, "render"));
    } catch (const Error& e) {
      a.result = e;
    }
    return a;
  }
}

}  // namespace client
