// A deterministic test double for server::RenderBackend: images are a
// closed-form function of (camera, pixel, frame seed), and a gate lets a test
// hold a render "on the GPU" to make supersede/cancel/deadline/shutdown
// ordering deterministic. Not used by ssdfd.
#pragma once

#include <server/backend.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace test {

// The fake's distance at pixel i for a camera whose position.x is px and a
// frame seed k: not monotone in k, so min-combining is observable.
inline float fake_distance(float px, size_t i, uint32_t k) {
  return 1.0f + px + float((i * 31u + k * 17u) % 13u) * 0.1f;
}
inline uint32_t fake_nearest(size_t i, uint32_t k) { return 1u + uint32_t((i + k) % 3u); }

class FakeBackend final : public server::RenderBackend {
 public:
  FakeBackend() {
    for (uint32_t id = 1; id <= 3; ++id)
      info_.objects.push_back(protocol::ObjectEntry{id, "obj" + std::to_string(id), "static", 12, {0, 0, 0}, {1, 1, 1}});
    info_.chunks = 3;
    info_.triangles = 36;
    info_.bounds_max = {1, 1, 1};
    info_.scene_dir = "fake";
  }

  void start() override {}
  void stop() override {}
  // The start-up probe (health check) without touching the render counters
  // tests wait on; fail_probe_ / probe_delay_ms_ are set before start().
  void probe() override {
    if (probe_delay_ms_ > 0) std::this_thread::sleep_for(std::chrono::milliseconds(probe_delay_ms_.load()));
    ++probes_;
    if (fail_probe_) throw std::runtime_error("fake probe failure");
  }
  std::atomic<bool> fail_probe_{false};
  std::atomic<int> probe_delay_ms_{0}, probes_{0};

  server::BackendImage render(const protocol::RenderRequest& r, const server::SessionScene& scene, uint32_t seed,
                              double wait_ms) override {
    {
      std::lock_guard lock(m_);
      last_scene_ = scene;
      last_wait_ms_ = wait_ms;
    }
    {
      std::unique_lock lock(m_);
      ++started_;
      cv_.notify_all();
      cv_.wait(lock, [&] { return !hold_; });
    }
    if (r.samples == 999) throw std::runtime_error("fake renderer failure (samples = 999)");
    if (delay_ms_ > 0) std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms_.load()));
    server::BackendImage img;
    img.width = r.camera.width;
    img.height = r.camera.height;
    img.color_height = img.height;
    const size_t n = size_t(img.width) * size_t(img.height);
    img.distance.resize(n);
    img.nearest_id.resize(n);
    img.color_rgba.resize(4 * n);
    // The session's scene state shifts every distance (time, and +1 per
    // moved object), so a test sees which state a render was made in.
    const float shift = float(scene.time_s) + float(scene.transforms.size());
    for (size_t i = 0; i < n; ++i) {
      float d = 0;
      for (int f = 0; f < r.frames; ++f) {
        float df = shift + fake_distance(r.camera.position[0], i, seed + uint32_t(f));
        if (f == 0 || df < d) {
          d = df;
          img.nearest_id[i] = fake_nearest(i, seed + uint32_t(f));
        }
      }
      img.distance[i] = d;
      // Pointwise colour of the distance, like the real colour map.
      img.color_rgba[4 * i + 0] = uint8_t(std::fmod(d * 50.0f, 256.0f));
      img.color_rgba[4 * i + 1] = 0;
      img.color_rgba[4 * i + 2] = 0;
      img.color_rgba[4 * i + 3] = 255;
    }
    img.stats_json = "{\"fake\":true}";
    // progressive / a deadline bound: the fake is "missing chunks" exactly
    // when asked not to wait, so the flag's plumbing is observable.
    img.complete = !(r.progressive && wait_ms == 0.0);
    ++finished_;
    return img;
  }

  protocol::PointQueryResult point_query(const protocol::PointQuery&, const server::SessionScene&) override {
    throw std::logic_error("not supported");
  }
  // A clearance analysis of three 5 ms batches (or, held, of batches until it
  // is stopped), reporting progress after each; finds the pair (1, 2) at
  // half the threshold.
  protocol::ClearanceResult clearance(const protocol::ClearanceRequest& q, const server::SessionScene&,
                                      const ClearanceProgressFn& progress) override {
    ++clearance_started_;
    protocol::ClearanceResult r;
    r.threshold_m = q.threshold_m;
    const uint64_t total = hold_clearance_ ? 1000000 : 3;
    for (uint64_t done = 1; done <= total; ++done) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      if (!progress(protocol::ClearanceProgress{done, total, done, 1, 5.0 * double(done)})) {
        r.cancelled = true;
        r.complete = false;
        ++clearance_stopped_;
        break;
      }
    }
    r.pairs = {{1, 2, q.threshold_m / 2, {0, 0, 0}, {q.threshold_m / 2, 0, 0}, protocol::ClearanceKind::Clearance}};
    return r;
  }
  bool supports_clearance() const override { return true; }
  std::atomic<bool> hold_clearance_{false};
  std::atomic<int> clearance_started_{0}, clearance_stopped_{0};

  const protocol::SceneInfo& scene_info() const override { return info_; }
  bool supports_point_query() const override { return false; }
  std::string describe() const override { return "fake"; }

  // ---- test controls (any thread) -----------------------------------------
  void hold() {
    std::lock_guard lock(m_);
    hold_ = true;
  }
  void release() {
    std::lock_guard lock(m_);
    hold_ = false;
    cv_.notify_all();
  }
  // Waits until at least n renders have started (are running or done).
  bool wait_started(int n, int timeout_ms = 5000) {
    std::unique_lock lock(m_);
    return cv_.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] { return started_ >= n; });
  }
  int started() {
    std::lock_guard lock(m_);
    return started_;
  }
  int finished() const { return finished_; }
  server::SessionScene last_scene() {
    std::lock_guard lock(m_);
    return last_scene_;
  }
  double last_wait_ms() {
    std::lock_guard lock(m_);
    return last_wait_ms_;
  }
  std::atomic<int> delay_ms_{0};

 private:
  protocol::SceneInfo info_;
  std::mutex m_;
  std::condition_variable cv_;
  bool hold_ = false;
  server::SessionScene last_scene_;
  double last_wait_ms_ = -1.0;
  int started_ = 0;
  std::atomic<int> finished_{0};
};

}  // namespace test
