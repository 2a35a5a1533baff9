// Default memory budgets from the machine (vgr/memory_budget.hpp).
#include <vgr/memory_budget.hpp>

#include <epoxy/gl.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <vector>

#include <unistd.h>

namespace vgr {

namespace fs = std::filesystem;

namespace {

constexpr uint64_t kMiB = 1ull << 20;
constexpr uint64_t kGiB = 1ull << 30;

// cgroup v1 writes "no limit" as LONG_MAX rounded down to the page size;
// anything that large is no limit (no machine has 4 EiB).
constexpr uint64_t kV1Unlimited = 1ull << 62;

struct CgroupMount {
  fs::path mount_point;  // under MemoryProbeFiles::root
  std::string root;      // the cgroup path the mount shows as its top ("/" unless namespaced)
};

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(s);
  while (std::getline(in, cur, sep)) out.push_back(cur);
  return out;
}

// /proc/self/mountinfo: "ID PARENT MAJ:MIN ROOT MOUNT_POINT OPTIONS [OPTIONAL...] - FSTYPE SOURCE SUPER_OPTIONS".
// The cgroup2 mount, and the v1 mount whose super options list "memory".
void find_mounts(const MemoryProbeFiles& files, std::optional<CgroupMount>& v2, std::optional<CgroupMount>& v1) {
  std::ifstream in(files.mountinfo);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::vector<std::string> f;
    for (std::string w; ls >> w;) f.push_back(w);
    const auto dash = std::find(f.begin(), f.end(), "-");
    if (f.size() < 5 || dash == f.end() || dash + 3 > f.end()) continue;
    const std::string& fstype = *(dash + 1);
    CgroupMount m{files.root / fs::path(f[4]).relative_path(), f[3]};
    if (fstype == "cgroup2" && !v2) v2 = m;
    if (fstype == "cgroup" && !v1) {
      const std::vector<std::string> opts = split(*(dash + 3), ',');
      if (std::find(opts.begin(), opts.end(), "memory") != opts.end()) v1 = m;
    }
  }
}

// The first line of a file, or nullopt.
std::optional<std::string> read_line(const fs::path& p) {
  std::ifstream in(p);
  std::string s;
  if (!in || !std::getline(in, s)) return std::nullopt;
  while (!s.empty() && (s.back() == '\r' || s.back() == ' ')) s.pop_back();
  return s;
}

std::optional<uint64_t> parse_u64(const std::string& s) {
  if (s.empty() || s.find_first_not_of("0123456789") != std::string::npos || s.size() > 20) return std::nullopt;
  try {
    return std::stoull(s);
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

// The smallest limit in `file` from the process' cgroup directory up to the
// mount point (a parent's limit bounds its children).
struct Found {
  uint64_t bytes = 0;
  fs::path file;
};
std::optional<Found> walk_limits(const CgroupMount& mount, std::string cgroup_path, const char* file, bool v1) {
  // A namespaced mount shows its own cgroup as the top: strip that prefix.
  if (mount.root != "/" && cgroup_path.rfind(mount.root, 0) == 0) cgroup_path = cgroup_path.substr(mount.root.size());
  const fs::path rel = fs::path(cgroup_path).relative_path();
  fs::path dir = rel.empty() ? mount.mount_point : mount.mount_point / rel;
  std::optional<Found> best;
  for (;;) {
    if (std::optional<std::string> s = read_line(dir / file)) {
      if (std::optional<uint64_t> v = parse_u64(*s); v && !(v1 && *v >= kV1Unlimited) && *v > 0)
        if (!best || *v < best->bytes) best = Found{*v, dir / file};
    }
    // Up to the mount point, never above it.
    const fs::path parent = dir.parent_path();
    if (dir == mount.mount_point || parent == dir || parent.native().size() < mount.mount_point.native().size())
      break;
    dir = parent;
  }
  return best;
}

uint64_t round_mib(uint64_t bytes) { return bytes >= kMiB ? bytes / kMiB * kMiB : bytes; }

Budget share(const MemoryLimit& limit, uint64_t divisor, uint64_t cap, const std::string& what) {
  if (limit.bytes == 0) return {cap, "the " + what + " cap (memory limit unknown)"};
  const uint64_t s = round_mib(limit.bytes / divisor);
  const std::string frac = "1/" + std::to_string(divisor) + " of " + limit.source;
  if (s >= cap) return {cap, "the " + what + " cap (" + frac + " is more)"};
  return {s, frac};
}

}  // namespace

std::string format_bytes(uint64_t bytes) {
  char buf[64];
  if (bytes >= kGiB)
    std::snprintf(buf, sizeof buf, "%.1f GiB", double(bytes) / double(kGiB));
  else if (bytes >= kMiB)
    std::snprintf(buf, sizeof buf, "%.0f MiB", double(bytes) / double(kMiB));
  else
    std::snprintf(buf, sizeof buf, "%.0f KiB", double(bytes) / 1024.0);
  return buf;
}

uint64_t physical_memory_bytes() {
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  return pages > 0 && page > 0 ? uint64_t(pages) * uint64_t(page) : 0;
}

MemoryLimit probe_memory_limit(uint64_t physical_bytes, const MemoryProbeFiles& files) {
  MemoryLimit out;
  if (physical_bytes) out = {physical_bytes, "physical memory " + format_bytes(physical_bytes)};
  std::optional<CgroupMount> v2, v1;
  find_mounts(files, v2, v1);
  // /proc/self/cgroup: "ID:CONTROLLERS:PATH"; v2 is "0::PATH".
  std::ifstream in(files.self_cgroup);
  std::string line;
  while (std::getline(in, line)) {
    const size_t a = line.find(':'), b = a == std::string::npos ? a : line.find(':', a + 1);
    if (b == std::string::npos) continue;
    const std::string controllers = line.substr(a + 1, b - a - 1), path = line.substr(b + 1);
    std::optional<Found> f;
    std::string kind;
    if (controllers.empty() && line.substr(0, a) == "0" && v2) {
      f = walk_limits(*v2, path, "memory.max", false);
      kind = "cgroup v2 memory.max";
    } else if (v1) {
      const std::vector<std::string> c = split(controllers, ',');
      if (std::find(c.begin(), c.end(), "memory") == c.end()) continue;
      f = walk_limits(*v1, path, "memory.limit_in_bytes", true);
      kind = "cgroup v1 memory.limit_in_bytes";
    }
    if (f && (out.bytes == 0 || f->bytes < out.bytes))
      out = {f->bytes, kind + " " + format_bytes(f->bytes) + " (" + f->file.parent_path().string() + ")"};
  }
  return out;
}

MemoryLimit probe_memory_limit() { return probe_memory_limit(physical_memory_bytes()); }

std::optional<GpuMemoryInfo> query_gpu_memory() {
  // Both report KiB.
  if (epoxy_has_gl_extension("GL_NVX_gpu_memory_info")) {
    constexpr GLenum kDedicatedVidmemNvx = 0x9047;  // GL_GPU_MEMORY_INFO_DEDICATED_VIDMEM_NVX
    GLint kib = 0;
    glGetIntegerv(kDedicatedVidmemNvx, &kib);
    if (glGetError() == GL_NO_ERROR && kib > 0)
      return GpuMemoryInfo{uint64_t(kib) * 1024, "GL_NVX_gpu_memory_info dedicated " + format_bytes(uint64_t(kib) * 1024)};
  }
  if (epoxy_has_gl_extension("GL_ATI_meminfo")) {
    constexpr GLenum kVboFreeMemoryAti = 0x87FB;  // GL_VBO_FREE_MEMORY_ATI: total free, largest block, aux
    GLint v[4] = {0, 0, 0, 0};
    glGetIntegerv(kVboFreeMemoryAti, v);
    if (glGetError() == GL_NO_ERROR && v[0] > 0)
      return GpuMemoryInfo{uint64_t(v[0]) * 1024, "GL_ATI_meminfo free " + format_bytes(uint64_t(v[0]) * 1024)};
  }
  return std::nullopt;
}

Budget default_gpu_budget(const MemoryLimit& limit, const std::optional<GpuMemoryInfo>& gpu) {
  constexpr uint64_t cap = 2 * kGiB;
  if (gpu && gpu->bytes > 0) {
    const uint64_t s = round_mib(gpu->bytes / 2);
    if (s >= cap) return {cap, "the GPU cap (1/2 of " + gpu->source + " is more)"};
    return {s, "1/2 of " + gpu->source};
  }
  // No figure from the driver: software rasterisers and integrated GPUs keep
  // buffers in system memory, so the budget is a share of it.
  return share(limit, 8, cap, "GPU");
}

DefaultBudgets default_budgets(const MemoryLimit& limit, const std::optional<GpuMemoryInfo>& gpu) {
  DefaultBudgets d;
  d.limit = limit;
  d.gpu = default_gpu_budget(limit, gpu);
  d.chunk_cache = share(limit, 16, 1 * kGiB, "chunk cache");
  d.ray_bvh = share(limit, 16, 1 * kGiB, "ray BVH");
  d.clearance_cache = share(limit, 64, 256 * kMiB, "clearance cache");
  return d;
}

}  // namespace vgr
