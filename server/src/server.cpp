// ssdfd core: Server's public methods (start, wait, shutdown), token
// comparison and the listen policy. The sessions live on one Asio loop
// thread, the jobs on one render thread; server_impl.hpp says which file does
// what, server.hpp the semantics.
#include <server/server.hpp>

#include <server/log.hpp>

#include "server_impl.hpp"

#include <algorithm>
#include <future>
#include <stdexcept>

namespace server {

bool constant_time_equal(const std::string& a, const std::string& b) {
  // Every byte of the longer string is visited whatever the contents, so the
  // time leaks at most the lengths.
  const size_t n = std::max(a.size(), b.size());
  unsigned diff = a.size() == b.size() ? 0u : 1u;
  for (size_t i = 0; i < n; ++i) {
    const unsigned ca = i < a.size() ? uint8_t(a[i]) : 0u;
    const unsigned cb = i < b.size() ? uint8_t(b[i]) : 0u;
    diff |= ca ^ cb;
  }
  volatile unsigned sink = diff;  // keep the loop from being short-circuited
  return sink == 0;
}

namespace {
void check_address_policy(const char* flag, const std::string& host, const std::string& token) {
  if (host.empty()) return;
  bool loopback = false;
  if (host == "localhost") {
    loopback = true;
  } else {
    asio::error_code ec;
    asio::ip::address a = asio::ip::make_address(host, ec);
    if (ec) throw std::invalid_argument(std::string(flag) + ": \"" + host + "\" is not an IP address (or localhost)");
    loopback = a.is_loopback();
  }
  if (!loopback && token.empty())
    throw std::invalid_argument(std::string(flag) + " " + host +
                                ": refusing a non-loopback listen address without --token-file");
}
}  // namespace

void check_listen_policy(const ServerConfig& c) {
  check_address_policy("--listen", c.listen_host, c.token);
  check_address_policy("--http", c.http_host, c.token);
  // The health endpoint says only ready / not ready: no token needed, but
  // the address must be one.
  if (c.health_port >= 0 && c.health_host != "localhost") {
    asio::error_code ec;
    asio::ip::make_address(c.health_host, ec);
    if (ec) throw std::invalid_argument("--health: \"" + c.health_host + "\" is not an IP address (or localhost)");
  }
}

Server::Impl::Impl(ServerConfig c, std::unique_ptr<RenderBackend> b)
    : cfg(std::move(c)), backend(std::move(b)), queue(size_t(std::max(1, cfg.max_queue_total))) {
  for (const auto& o : backend->scene_info().objects) object_ids.insert(o.id);
}

Server::Server(ServerConfig config, std::unique_ptr<RenderBackend> backend)
    : impl_(std::make_unique<Impl>(std::move(config), std::move(backend))) {}

Server::~Server() {
  if (impl_->started) {
    request_shutdown();
    wait();
  }
}

void Server::start() {
  Impl& m = *impl_;
  if (m.started) throw std::logic_error("Server::start called twice");
  check_listen_policy(m.cfg);
  std::promise<void> ready;
  std::future<void> ready_f = ready.get_future();
  m.render_thread = std::thread([&m, &ready] { m.render_loop(ready); });
  try {
    ready_f.get();  // backend start failure is rethrown here
  } catch (...) {
    m.render_thread.join();
    throw;
  }
  m.analysis_thread = std::thread([&m] { m.analysis_loop(); });
  try {
    m.listen();
  } catch (...) {
    m.queue.stop();
    m.analysis_queue.stop();
    m.render_thread.join();
    m.analysis_thread.join();
    throw;
  }
  m.work.emplace(asio::make_work_guard(m.io));
  if (m.cfg.handle_signals) {
    m.signals.add(SIGINT);
    m.signals.add(SIGTERM);
    m.signals.async_wait([&m](const asio::error_code& ec, int sig) {
      if (!ec) m.begin_shutdown(sig == SIGTERM ? "SIGTERM" : "SIGINT");
    });
  }
  m.sweep();
  m.started = true;
  log_event(LogLevel::Info, "listening",
            {{"tcp", m.bound_port >= 0 ? m.cfg.listen_host + ":" + std::to_string(m.bound_port) : std::string("-")},
             {"unix", m.cfg.unix_path.empty() ? std::string("-") : m.cfg.unix_path},
             {"http", m.http_port >= 0 ? m.cfg.http_host + ":" + std::to_string(m.http_port) : std::string("-")},
             {"backend", m.backend->describe()},
             {"token", m.cfg.token.empty() ? "off" : "on"},
             {"health", m.bound_health_port >= 0 ? m.cfg.health_host + ":" + std::to_string(m.bound_health_port)
                                                 : std::string("-")}});
  m.loop_thread = std::thread([&m] { m.io.run(); });
}

int Server::port() const { return impl_->bound_port; }
int Server::http_port() const { return impl_->http_port; }

int Server::health_port() const { return impl_->bound_health_port; }

bool Server::ready() const { return impl_->is_ready(); }

std::string Server::tcp_endpoint() const {
  return impl_->bound_port < 0 ? std::string() : impl_->cfg.listen_host + ":" + std::to_string(impl_->bound_port);
}

void Server::request_shutdown() {
  if (!impl_->started) return;
  asio::post(impl_->io, [m = impl_.get()] { m->begin_shutdown("requested"); });
}

void Server::wait() {
  std::lock_guard lock(impl_->wait_mutex);
  if (!impl_->started || impl_->joined) return;
  impl_->loop_thread.join();
  impl_->queue.stop();
  impl_->analysis_queue.stop();
  impl_->render_thread.join();
  impl_->analysis_thread.join();
  if (impl_->http) impl_->http->join();
  impl_->joined = true;
}

}  // namespace server
