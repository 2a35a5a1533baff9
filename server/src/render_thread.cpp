// ssdfd's render thread: owns the backend (and so the GL context), pops jobs,
// keeps each session's refinement state and posts answers back to the loop.
// See server.hpp for the semantics.
#include "server_impl.hpp"

#include <vgr/format/png.hpp>

#include <server/log.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace server {

using protocol::ErrorCode;

namespace {

// Canonical bytes of everything that makes two renders "the same view"
// (docs/architecture.md §4 refinement): camera, kernel parameters, A-buffer mode, guard
// band, scene state (time and every transform the session set).
// Not: refine/progressive/deadline/frames, nor the outputs but the witness.
std::string refine_key(const protocol::RenderRequest& r, const SessionScene& scene) {
  std::string k;
  auto put = [&](const void* p, size_t n) { k.append(static_cast<const char*>(p), n); };
  put(&r.camera, sizeof r.camera);  // plain floats/ints, no padding (3*12 + 12 + 8 bytes)
  k += r.kernel;
  k += '\0';
  put(&r.samples, sizeof r.samples);
  put(&r.radius_m, sizeof r.radius_m);
  const uint64_t nq = r.query_set.size(), ne = r.environment_set.size();
  put(&nq, 8);
  put(r.query_set.data(), nq * 4);
  put(&ne, 8);
  put(r.environment_set.data(), ne * 4);
  k += r.abuffer;
  k += '\0';
  k += r.capture;
  k += '\0';
  put(&r.guard_px, sizeof r.guard_px);
  put(&r.threshold_m, sizeof r.threshold_m);
  put(&r.directed_cone, sizeof r.directed_cone);
  put(&r.cone_half_angle_deg, sizeof r.cone_half_angle_deg);
  put(&r.subpixel, sizeof r.subpixel);
  // Frames with witness points combine only with frames that have them.
  const bool witness = (r.outputs & protocol::kOutWitness) != 0;
  put(&witness, sizeof witness);
  put(&scene.time_s, sizeof scene.time_s);
  for (const auto& [id, m] : scene.transforms) {
    put(&id, sizeof id);
    put(m.data(), sizeof(float) * 16);
  }
  return k;
}
static_assert(sizeof(protocol::CameraMsg) == 3 * 12 + 12 + 8, "CameraMsg must have no padding for refine_key");

bool is_sampling_kernel(const std::string& k) { return k == "random" || k == "halton" || k == "directed"; }

}  // namespace

void Server::Impl::render_loop(std::promise<void>& ready) {
  try {
    backend->start();
    ready.set_value();
  } catch (...) {
    ready.set_exception(std::current_exception());
    return;
  }
  run_probe();  // before any job: the health check's proof that the renderer works
  std::unordered_map<uint64_t, RefineState> refine;
  std::optional<Job> job;
  std::vector<uint64_t> dropped;
  while (queue.pop(job, dropped)) {
    for (uint64_t sid : dropped) refine.erase(sid);
    dropped.clear();
    if (!job) continue;
    std::vector<uint8_t> frame;
    ErrorCode code = ErrorCode::None;
    std::string message;
    const auto t0 = Clock::now();
    if (t0 > job->deadline) {
      code = ErrorCode::DeadlineExceeded;
      message = "render could not start within its deadline of " + std::to_string(job->render.deadline_ms) +
                " ms (waited " + std::to_string(int(ms_between(job->received, t0))) + " ms)";
    } else {
      try {
        if (job->kind == Job::Kind::Render) {
          frame = run_render(*job, refine[job->session], t0);
        } else {
          frame = protocol::encode(job->request, backend->point_query(job->point, job->scene));
        }
      } catch (const BackendError& e) {
        code = e.code;
        message = e.message;
      } catch (const std::exception& e) {
        code = ErrorCode::Internal;
        message = std::string("renderer: ") + e.what();
      }
    }
    queue.finish_one();
    post_job_done(*job, std::move(frame), code, std::move(message));
    if (queue.depth() == 0) backend->idle();
  }
  try {
    backend->stop();
  } catch (const std::exception& e) {
    log_event(LogLevel::Error, "backend_stop_failed", {{"what", e.what()}});
  }
}

void Server::Impl::run_probe() {
  const auto t0 = Clock::now();
  std::string failure;
  try {
    backend->probe();
  } catch (const BackendError& e) {
    failure = e.message;
  } catch (const std::exception& e) {
    failure = e.what();
  }
  const double ms = ms_between(t0, Clock::now());
  {
    std::lock_guard lock(stats_mutex);
    probe_ms = ms;
    probe_message = failure;
  }
  probe_state = int(failure.empty() ? ProbeState::Ok : ProbeState::Failed);
  if (failure.empty())
    log_event(LogLevel::Info, "probe_ok", {{"ms", std::to_string(ms)}});
  else
    log_event(LogLevel::Error, "probe_failed", {{"ms", std::to_string(ms)}, {"error", failure}});
}

std::vector<uint8_t> Server::Impl::run_render(const Job& job, RefineState& st, Clock::time_point t0) {
  const protocol::RenderRequest& r = job.render;
  const std::string key = refine_key(r, job.scene);
  const bool refined = r.refine && st.valid && st.key == key;
  const uint32_t seed = refined ? uint32_t(st.frames) : 0u;
  // What is left of the deadline bounds the renderer's wait for chunks
  // (docs/architecture.md §5 completeness: at the bound the frame is drawn with what is
  // resident and flagged incomplete, never silently).
  double wait_ms = 0.0;
  if (job.deadline != Clock::time_point::max()) wait_ms = std::max(1.0, ms_between(t0, job.deadline));
  BackendImage img = backend->render(r, job.scene, seed, wait_ms);
  renderer_cpu_bytes = img.cpu_resident_bytes;
  renderer_gpu_bytes = img.gpu_resident_bytes;
  const size_t n = size_t(r.camera.width) * size_t(r.camera.height);
  if (img.width != r.camera.width || img.height != r.camera.height || img.distance.size() != n ||
      img.nearest_id.size() != n || img.color_height < img.height ||
      img.color_rgba.size() != size_t(img.width) * size_t(img.color_height) * 4)
    throw std::runtime_error("backend returned an image of the wrong size");
  const bool want_truth = r.outputs & ~uint32_t(protocol::kOutAll);
  if (want_truth && (img.visible_id.size() != n || img.depth.size() != n || img.error_bound.size() != n ||
                     ((r.outputs & protocol::kOutWitness) && img.witness.size() != 3 * n)))
    throw BackendError{protocol::ErrorCode::Unsupported, "render: this backend has no per-pixel truth outputs"};
  if (refined) {
    // Min-combine (docs/architecture.md §4). The colour map is a pointwise function of
    // the distance, so taking the colour of the frame that won each pixel
    // is exactly the colour of the combined distance.
    BackendImage& acc = st.image;
    for (size_t i = 0; i < n; ++i) {
      const float d = img.distance[i];
      if (d < acc.distance[i]) {  // NaN never wins: no-surface pixels stay NaN in both
        acc.distance[i] = d;
        acc.nearest_id[i] = img.nearest_id[i];
        std::memcpy(&acc.color_rgba[4 * i], &img.color_rgba[4 * i], 4);
        // The winning frame's witness and bound go with its distance.
        if (acc.witness.size() == 3 * n && img.witness.size() == 3 * n)
          std::memcpy(&acc.witness[3 * i], &img.witness[3 * i], 3 * sizeof(float));
        if (acc.error_bound.size() == n && img.error_bound.size() == n) acc.error_bound[i] = img.error_bound[i];
      }
    }
    acc.stats_json = std::move(img.stats_json);
    acc.complete = acc.complete && img.complete;
    if (acc.error_bound_m >= 0.0f && img.error_bound_m >= 0.0f) {
      acc.error_bound_m = 0.0f;
      for (float b : acc.error_bound)
        if (std::isfinite(b)) acc.error_bound_m = std::max(acc.error_bound_m, b);
    } else {
      acc.error_bound_m = -1.0f;
    }
    st.frames += r.frames;
  } else {
    st.valid = true;
    st.key = key;
    st.frames = r.frames;
    st.image = std::move(img);
  }
  const BackendImage& a = st.image;
  protocol::RenderResult out;
  out.width = a.width;
  out.height = a.height;
  out.color_height = a.color_height;
  out.complete = a.complete;
  out.refined = refined;
  out.frames_accumulated = st.frames;
  out.accumulated_samples = is_sampling_kernel(r.kernel) ? uint64_t(r.samples) * uint64_t(st.frames) : 0;
  out.outputs = r.outputs;
  if (r.outputs & protocol::kOutDistance) out.distance = a.distance;
  if (r.outputs & protocol::kOutNearestId) out.nearest_id = a.nearest_id;
  if (r.outputs & protocol::kOutColor) out.color_png = vgr::encode_png(a.color_rgba, a.width, a.color_height);
  if (r.outputs & protocol::kOutVisibleId) out.visible_id = a.visible_id;
  if (r.outputs & protocol::kOutDepth) out.depth = a.depth;
  if (r.outputs & protocol::kOutWitness) out.witness = a.witness;
  if (r.outputs & protocol::kOutErrorBound) out.error_bound = a.error_bound;
  out.error_bound_m = a.error_bound_m;
  out.stats_json = a.stats_json;
  const auto t1 = Clock::now();
  out.queue_ms = ms_between(job.received, t0);
  out.render_ms = ms_between(t0, t1);
  {
    std::lock_guard lock(stats_mutex);
    ++renders;
    frame_ms_last = out.render_ms;
    frame_ms_sum += out.render_ms;
    frame_ms_max = std::max(frame_ms_max, out.render_ms);
  }
  log_event(LogLevel::Info, "render",
            {{"session", job.session}, {"request", job.request}, {"kernel", r.kernel},
             {"size", std::to_string(r.camera.width) + "x" + std::to_string(r.camera.height)},
             {"refined", refined ? "true" : "false"}, {"frames", st.frames},
             {"queue_ms", std::to_string(out.queue_ms)}, {"render_ms", std::to_string(out.render_ms)}});
  return protocol::encode(job.request, out);
}

}  // namespace server
