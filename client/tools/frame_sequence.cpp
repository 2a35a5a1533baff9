// The frame loop of ssdf-client flythrough and animate; see frame_sequence.hpp.
#include "frame_sequence.hpp"

#include <client/outputs.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <thread>
#include <atomic>

#include <unistd.h>

namespace ssdf_client {

namespace {

struct FrameSummary {  // one row of frames.csv, from stats.json
  long frame = 0;
  double ms = 0;
  double min_m = std::numeric_limits<double>::infinity();
  uint32_t a = 0, b = 0;
  uint64_t under = 0;
  bool complete = true;
};

FrameSummary summarise(long frame, double ms, const std::string& stats_json) {
  FrameSummary s;
  s.frame = frame;
  s.ms = ms;
  const auto j = nlohmann::json::parse(stats_json, nullptr, false);
  if (j.is_discarded()) return s;
  if (j.contains("min_distance") && j["min_distance"].is_object()) {
    s.min_m = j["min_distance"].value("m", s.min_m);
    if (j["min_distance"].contains("objects") && j["min_distance"]["objects"].size() == 2) {
      s.a = j["min_distance"]["objects"][0].get<uint32_t>();
      s.b = j["min_distance"]["objects"][1].get<uint32_t>();
    }
  }
  s.under = j.value("pixels_under_threshold", uint64_t(0));
  s.complete = j.value("complete", true);
  return s;
}

std::string csv_row(const FrameSummary& s) {
  char buf[256];
  char min[32] = "inf";
  if (std::isfinite(s.min_m)) std::snprintf(min, sizeof min, "%.9g", s.min_m);
  std::snprintf(buf, sizeof buf, "%ld,%.3f,%s,%u,%u,%llu,%s\n", s.frame, s.ms, min, s.a, s.b,
                static_cast<unsigned long long>(s.under), s.complete ? "true" : "false");
  return buf;
}
constexpr const char* kFramesCsvHeader = "frame,ms,min_distance_m,object_a,object_b,pixels_under_threshold,complete\n";

// Progress bar with ETA on stderr ("\r" redraw on a terminal, a line every
// 10% otherwise).
class Progress {
 public:
  Progress(long total, bool quiet) : total_(total), quiet_(quiet), tty_(::isatty(2)), t0_(Clock::now()) {}
  void update(long done, long rendered) {
    if (quiet_ || total_ <= 0) return;
    const double el = ms_since(t0_) / 1000.0;
    const double eta = rendered > 0 ? el / double(rendered) * double(total_ - done) : 0.0;
    const int width = 30, fill = int(double(width) * double(done) / double(total_));
    const int pct = int(100.0 * double(done) / double(total_));
    if (!tty_ && pct / 10 == last_decile_ && done != total_) return;
    last_decile_ = pct / 10;
    std::fprintf(stderr, "%sflythrough [%s%s] %ld/%ld %3d%% elapsed %.1fs ETA %.1fs%s", tty_ ? "\r" : "",
                 std::string(size_t(fill), '#').c_str(), std::string(size_t(width - fill), '.').c_str(), done, total_,
                 pct, el, eta, tty_ ? "" : "\n");
    if (tty_ && done == total_) std::fprintf(stderr, "\n");
  }

 private:
  long total_;
  bool quiet_, tty_;
  Clock::time_point t0_;
  int last_decile_ = -1;
};

}  // namespace

namespace {

// Worker i's connection: the i-th server of the --server list first, the
// others as its fallbacks.
client::ConnectOptions worker_options(const client::ConnectOptions& base, size_t i) {
  std::vector<std::string> all = {base.address};
  all.insert(all.end(), base.fallback_addresses.begin(), base.fallback_addresses.end());
  std::rotate(all.begin(), all.begin() + std::ptrdiff_t(i % all.size()), all.end());
  client::ConnectOptions o = base;
  o.address = all.front();
  o.fallback_addresses.assign(all.begin() + 1, all.end());
  return o;
}

// Moves the finished folder PART over DIR (a frame is on disk whole or not
// at all: a killed run or a full disk leaves at most a *.part folder, which
// the next run replaces).
void publish_dir(const fs::path& part, const fs::path& dir) {
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::rename(part, dir, ec);
  if (ec) throw client::Error(client::Error::Kind::Io, dir.string() + ": cannot rename " + part.filename().string() +
                                                           " over it: " + ec.message());
}

}  // namespace

void render_frame_sequence(Context& ctx, const protocol::SceneInfo& si, const RenderOptions& run,
                           const std::vector<client::PathFrame>& path, bool resume, int parallel) {
  for (size_t k = 0; k < path.size(); ++k)
    for (const auto& [id, m] : path[k].objects) object_of(si, id, "path frame " + std::to_string(k));
  const fs::path dir = run.out;
  fs::create_directories(dir);
  std::vector<FrameSummary> rows(path.size());
  std::vector<bool> have(path.size(), false);
  std::map<std::pair<uint32_t, uint32_t>, std::pair<long, client::ClearancePair>> worst_pairs;
  const float threshold_m = run.threshold_mm * 1e-3f;
  const bool clearance = threshold_m > 0.0f && !run.no_clearance;
  auto frame_dir = [&](size_t k) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05zu", k);
    return dir / name;
  };
  auto merge_clearance = [&](long k, const client::ClearanceReport& rep) {
    for (const auto& p : rep.pairs) {
      auto [it, fresh] = worst_pairs.try_emplace({p.a, p.b}, k, p);
      if (!fresh && p.min_m < it->second.second.min_m) it->second = {k, p};
    }
  };
  long skipped = 0;
  if (resume)
    for (size_t k = 0; k < path.size(); ++k) {
      const fs::path fd = frame_dir(k);
      if (!client::render_files_complete(fd) || !fs::is_regular_file(fd / "frame.json")) continue;
      const auto meta = nlohmann::json::parse(read_text(fd / "frame.json"), nullptr, false);
      rows[k] = summarise(long(k), meta.is_discarded() ? 0.0 : meta.value("ms", 0.0), read_text(fd / "stats.json"));
      have[k] = true;
      ++skipped;
    }
  Progress progress(long(path.size()), ctx.common.quiet);
  long done = skipped, rendered = 0;
  if (skipped && !ctx.common.quiet) std::fprintf(stderr, "flythrough: --resume: %ld of %zu frames already on disk\n", skipped, path.size());
  {
    std::ofstream csv(dir / "frames.csv.part", std::ios::binary);
    csv << kFramesCsvHeader;
    for (size_t k = 0; k < path.size(); ++k)
      if (have[k]) csv << csv_row(rows[k]);
  }
  std::ofstream csv(dir / "frames.csv.part", std::ios::binary | std::ios::app);
  for (size_t k = 0; k < path.size(); ++k) {
    const fs::path fd = frame_dir(k);
    if (!have[k] || !clearance || !fs::is_regular_file(fd / "clearance.json")) continue;
    // Fold the saved per-frame report into the whole-run one.
    const auto j = nlohmann::json::parse(read_text(fd / "clearance.json"), nullptr, false);
    client::ClearanceReport rep;
    if (!j.is_discarded())
      for (const auto& p : j.value("pairs", nlohmann::json::array())) {
        client::ClearancePair cp;
        cp.a = p["objects"][0];
        cp.b = p["objects"][1];
        cp.name_a = p["object_names"][0];
        cp.name_b = p["object_names"][1];
        cp.min_m = p["min_distance_m"];
        cp.pixel_x = p["pixel"][0];
        cp.pixel_y = p["pixel"][1];
        cp.world = {p["world"][0], p["world"][1], p["world"][2]};
        cp.pixels = p["pixels"];
        rep.pairs.push_back(cp);
      }
    merge_clearance(long(k), rep);
  }

  // One worker per connection; each poses its own session per frame (the
  // scene state is per session on the server: only changes are sent;
  // objects a frame does not list go back to their own pose). Frames are
  // handed out in order; each is a pure function of its path entry, so the
  // files do not depend on which connection rendered them.
  struct Worker {
    client::Client* c = nullptr;
    std::map<uint32_t, std::array<float, 16>> posed;
    double posed_time = std::numeric_limits<double>::quiet_NaN();
  };
  std::mutex m;  // rows, have, worst_pairs, csv, progress, counters, failure
  std::atomic<size_t> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr failure;
  auto render_frame = [&](Worker& w, size_t k) {
    client::Client& c = *w.c;
    const client::PathFrame& f = path[k];
    if (f.has_time && !(f.time == w.posed_time)) {
      c.set_animation_time(f.time, ctx.call);
      w.posed_time = f.time;
    }
    for (auto it = w.posed.begin(); it != w.posed.end();) {
      if (f.objects.count(it->first)) {
        ++it;
        continue;
      }
      c.reset_object_transform(it->first, ctx.call);
      it = w.posed.erase(it);
    }
    for (const auto& [id, mat] : f.objects) {
      auto it = w.posed.find(id);
      if (it != w.posed.end() && it->second == mat) continue;
      c.set_object_transform(id, mat, ctx.call);
      w.posed[id] = mat;
    }
    const auto tf = Clock::now();
    protocol::RenderRequest req = make_request(run, f.camera);
    if (clearance) ask_for_truth(req, c);
    const client::RenderOutput out = c.render(req, ctx.call);
    const double ms = ms_since(tf);
    const fs::path fd = frame_dir(k), part = fd.string() + ".part";
    std::error_code ec;
    fs::remove_all(part, ec);
    client::ClearanceReport rep;
    try {
      if (clearance) {
        rep = client::clearance_report(c, req.camera, out, threshold_m, &si);
        client::write_clearance(part, rep);
      }
      fs::create_directories(part);
      nlohmann::json objects = nlohmann::json::array();
      for (const auto& [id, mat] : f.objects) objects.push_back({{"id", id}, {"matrix", mat}});
      write_text_atomic(part / "frame.json",
                        nlohmann::json({{"frame", k}, {"ms", ms}, {"time", f.time},
                                        {"camera", nlohmann::json::parse(client::camera_to_json(req.camera))},
                                        {"objects", objects}})
                                .dump(2) + "\n");
      client::write_render_files(part, out);  // stats.json last: the frame is whole
      publish_dir(part, fd);
    } catch (...) {
      fs::remove_all(part, ec);  // no partial frame left behind (a full disk, say)
      throw;
    }
    std::lock_guard lock(m);
    if (clearance) merge_clearance(long(k), rep);
    rows[k] = summarise(long(k), ms, out.stats_json);
    have[k] = true;
    csv << csv_row(rows[k]) << std::flush;
    ++done;
    ++rendered;
    progress.update(done, rendered);
  };
  const std::vector<bool> on_disk = have;  // read by every worker; `have` changes under m
  auto work = [&](Worker& w) {
    try {
      for (size_t k; !failed && (k = next++) < path.size();)
        if (!on_disk[k]) render_frame(w, k);
    } catch (...) {
      std::lock_guard lock(m);
      if (!failure) failure = std::current_exception();
      failed = true;
    }
  };
  ctx.what = "flythrough frame";
  const size_t todo = path.size() - size_t(skipped);
  const size_t workers = std::max<size_t>(1, std::min(size_t(std::max(1, parallel)), todo));
  std::vector<client::Client> extra;  // connections 2..N
  try {
    for (size_t i = 1; i < workers; ++i) extra.push_back(client::Client::connect(worker_options(ctx.client.options(), i)));
  } catch (const client::Error&) {
    ctx.what = "flythrough: --parallel connection";
    throw;
  }
  std::vector<Worker> ws(workers);
  ws[0].c = &ctx.client;
  for (size_t i = 1; i < workers; ++i) ws[i].c = &extra[i - 1];
  {
    std::vector<std::thread> threads;
    for (size_t i = 1; i < workers; ++i) threads.emplace_back(work, std::ref(ws[i]));
    work(ws[0]);
    for (auto& t : threads) t.join();
  }
  if (failure) {
    csv.close();
    std::error_code ec;
    fs::remove(dir / "frames.csv.part", ec);  // the frames on disk are whole; --resume finds them
    std::rethrow_exception(failure);
  }
  csv.close();
  {  // rows in frame order
    std::string text = kFramesCsvHeader;
    for (const auto& r : rows) text += csv_row(r);
    write_text_atomic(dir / "frames.csv", text);
    fs::remove(dir / "frames.csv.part");
  }
  if (clearance) {
    client::ClearanceReport all;
    all.threshold_m = threshold_m;
    nlohmann::json pairs = nlohmann::json::array();
    std::string csv_text = "frame,object_a,object_b,name_a,name_b,min_distance_m,pixel_x,pixel_y,world_x,world_y,world_z\n";
    std::vector<std::pair<long, client::ClearancePair>> sorted;
    for (const auto& [key, v] : worst_pairs) sorted.push_back(v);
    std::sort(sorted.begin(), sorted.end(), [](const auto& x, const auto& y) { return x.second.min_m < y.second.min_m; });
    for (const auto& [k, p] : sorted) {
      pairs.push_back({{"frame", k}, {"objects", {p.a, p.b}}, {"object_names", {p.name_a, p.name_b}},
                       {"min_distance_m", p.min_m}, {"pixel", {p.pixel_x, p.pixel_y}},
                       {"world", {p.world[0], p.world[1], p.world[2]}}});
      char buf[512];
      std::snprintf(buf, sizeof buf, "%ld,%u,%u,\"%s\",\"%s\",%.9g,%d,%d,%.9g,%.9g,%.9g\n", k, p.a, p.b,
                    p.name_a.c_str(), p.name_b.c_str(), double(p.min_m), p.pixel_x, p.pixel_y, double(p.world[0]),
                    double(p.world[1]), double(p.world[2]));
      csv_text += buf;
    }
    write_text_atomic(dir / "clearance.json",
                      nlohmann::json({{"threshold_m", threshold_m}, {"frames", path.size()}, {"pairs", pairs}}).dump(2) + "\n");
    write_text_atomic(dir / "clearance.csv", csv_text);
  }
  // Summary: the worst frame.
  const FrameSummary* worst = nullptr;
  long incomplete = 0;
  for (const auto& r : rows) {
    if (!r.complete) ++incomplete;
    if (!worst || r.min_m < worst->min_m) worst = &r;
  }
  if (worst && std::isfinite(worst->min_m))
    std::printf("flythrough: %zu frames in %s (%ld rendered, %ld resumed); worst frame %ld: min distance %.4f m "
                "between %s (%u) and %s (%u)%s\n",
                path.size(), dir.c_str(), rendered, skipped, worst->frame, worst->min_m,
                name_of(si, worst->a).c_str(), worst->a, name_of(si, worst->b).c_str(), worst->b,
                incomplete ? (", " + std::to_string(incomplete) + " incomplete frame(s)").c_str() : "");
  else
    std::printf("flythrough: %zu frames in %s (%ld rendered, %ld resumed); all clear within D\n", path.size(),
                dir.c_str(), rendered, skipped);
}

}  // namespace ssdf_client
