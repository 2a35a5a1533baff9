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

Client Client::connect(const ConnectOptions& options) {
  Client c;
  c.options_ = options;
  c.reconnect();
  return c;
}

void Client::reconnect() {
  sock_.close();
  outstanding_.clear();
  abandoned_.clear();
  stash_.clear();
  try {
    sock_ = protocol::SyncClient::connect(options_.address, options_.timeout_ms);
  } catch (const protocol::ClientError& e) {
    throw Error(Error::Kind::Connect, "cannot connect to " + options_.address + ": " + os_reason(e.what()));
  }
  std::variant<protocol::Welcome, protocol::ProtocolError> w;
  try {
    w = sock_.hello(options_.token, options_.client_name);
  } catch (const protocol::ClientError& e) {
    sock_.close();
    throw Error(Error::Kind::Connect, "handshake with " + options_.address + " failed: " + e.what());
  }
  if (w.index() == 1) {
    sock_.close();
    const auto& e = std::get<1>(w);
    if (e.code == ErrorCode::BadToken)
      throw Error(Error::Kind::Auth,
                  "server " + options_.address + " refused the token (" +
                      (options_.token.empty() ? std::string("none given; use --token-file") : "wrong token") + ")",
                  e.code);
    throw server_error(e, "handshake with " + options_.address);
  }
  welcome_ = std::get<0>(w);
}

void Client::require_connected() const {
  if (!sock_) throw Error(Error::Kind::Io, "not connected to " + options_.address + " (call reconnect())");
}

std::optional<protocol::Frame> Client::next_frame(int timeout_ms) {
  try {
    return sock_.try_receive(timeout_ms);
  } catch (const protocol::ClientError& e) {
    sock_.close();
    throw Error(Error::Kind::Io, "connection to " + options_.address + " lost: " + e.what());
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
      throw Error(Error::Kind::Timeout, "request " + std::to_string(id) + " to " + options_.address +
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
                                     std::to_string(rid) + " from " + options_.address);
  }
}

protocol::SceneInfo Client::scene_info(const CallOptions& call) {
  require_connected();
  const uint64_t id = sock_.next_id();
  sock_.send(protocol::encode(id, protocol::SceneInfoRequest{}));
  return decode_or_throw<protocol::SceneInfo>(wait_for(id, call), protocol::decode_scene_info, sock_.limits,
                                              "scene info");
}

protocol::Stats Client::stats(const CallOptions& call) {
  require_connected();
  const uint64_t id = sock_.next_id();
  sock_.send(protocol::encode(id, protocol::StatsRequest{}));
  return decode_or_throw<protocol::Stats>(wait_for(id, call), protocol::decode_stats, sock_.limits, "stats");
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
  require_connected();
  const auto t0 = Clock::now();
  const uint64_t id = sock_.next_id();
  sock_.send(protocol::encode(id, request));
  RenderOutput o = to_output(decode_or_throw<protocol::RenderResult>(wait_for(id, call), protocol::decode_render_result,
                                                                     sock_.limits, "render"));
  o.round_trip_ms = ms_since(t0);
  return o;
}

protocol::PointQueryResult Client::point_query(const protocol::PointQuery& query, const CallOptions& call) {
  require_connected();
  const uint64_t id = sock_.next_id();
  sock_.send(protocol::encode(id, query));
  protocol::PointQueryResult r = decode_or_throw<protocol::PointQueryResult>(
      wait_for(id, call), protocol::decode_point_query_result, sock_.limits, "point query");
  if (r.distance.size() != query.points.size() || r.object_id.size() != query.points.size() ||
      r.closest.size() != query.points.size())
    throw Error(Error::Kind::Io, "point query: " + std::to_string(query.points.size()) + " points sent, " +
                                     std::to_string(r.distance.size()) + " answers received");
  return r;
}

protocol::ClearanceResult Client::clearance(const protocol::ClearanceRequest& request,
                                            const std::function<void(const protocol::ClearanceProgress&)>& progress,
                                            const CallOptions& call) {
  require_connected();
  const uint64_t id = sock_.next_id();
  sock_.send(protocol::encode(id, request));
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
}

void Client::set_animation_time(double time_s, const CallOptions& call) {
  require_connected();
  const uint64_t id = sock_.next_id();
  sock_.send(protocol::encode(id, protocol::SetAnimationTime{time_s}));
  decode_or_throw<protocol::Ack>(wait_for(id, call), protocol::decode_ack, sock_.limits, "set animation time");
}

void Client::set_object_transform(uint32_t object_id, const std::array<float, 16>& matrix, const CallOptions& call) {
  require_connected();
  const uint64_t id = sock_.next_id();
  sock_.send(protocol::encode(id, protocol::SetObjectTransform{object_id, matrix, false}));
  decode_or_throw<protocol::Ack>(wait_for(id, call), protocol::decode_ack, sock_.limits,
                                 "set transform of object " + std::to_string(object_id));
}

void Client::reset_object_transform(uint32_t object_id, const CallOptions& call) {
  require_connected();
  const uint64_t id = sock_.next_id();
  sock_.send(protocol::encode(id, protocol::SetObjectTransform{object_id, {}, true}));
  decode_or_throw<protocol::Ack>(wait_for(id, call), protocol::decode_ack, sock_.limits,
                                 "reset transform of object " + std::to_string(object_id));
}

uint64_t Client::submit_render(const protocol::RenderRequest& request) {
  require_connected();
  const uint64_t id = sock_.next_id();
  sock_.send(protocol::encode(id, request));
  outstanding_.insert(id);
  return id;
}

void Client::cancel(uint64_t request_id) {
  require_connected();
  const uint64_t id = sock_.next_id();
  abandoned_.insert(id);  // the CancelResult itself is of no interest
  sock_.send(protocol::encode(id, protocol::Cancel{request_id}));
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
                                       std::to_string(rid) + " from " + options_.address);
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
