// vgr/memory_budget.hpp — default memory budgets derived from the machine
// (docs/architecture.md §13, "Memory budgets").
//
// The renderer's and the server's caches are each bounded by a byte budget
// (GPU chunk meshes, decoded chunks on the CPU, the ray capture's / point
// queries' per-chunk BVHs, a clearance analysis' cache). Their defaults are
// shares of the memory the process may use — the smaller of the physical
// memory and the cgroup limit of a container — capped at the values of a
// 16 GiB machine; the GPU's is a share of the memory the GL driver reports
// (GL_NVX_gpu_memory_info, GL_ATI_meminfo) where it reports any, else of the
// system memory (llvmpipe and integrated GPUs keep "GPU" buffers there).
// Explicit flags still override; the sources say where each value came from.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

namespace vgr {

// How much memory the process may use, and why.
struct MemoryLimit {
  uint64_t bytes = 0;  // 0 = unknown
  std::string source;  // e.g. "physical memory 23.5 GiB" or "cgroup v2 memory.max 4.0 GiB (/sys/fs/cgroup/k8s/pod)"
};

// The files read by probe_memory_limit (tests point them into a temporary
// directory). Mount points read from `mountinfo` are taken relative to
// `root`.
struct MemoryProbeFiles {
  std::filesystem::path self_cgroup = "/proc/self/cgroup";
  std::filesystem::path mountinfo = "/proc/self/mountinfo";
  std::filesystem::path root = "/";
};

// Physical memory (sysconf _SC_PHYS_PAGES × _SC_PAGESIZE), 0 if unknown.
uint64_t physical_memory_bytes();

// The smaller of `physical_bytes` and the memory cgroup limits of this
// process: cgroup v2 memory.max and v1 memory.limit_in_bytes of its cgroup
// and every ancestor up to the mount (limits are hierarchical; "max" and v1's
// near-2^63 "unlimited" are no limit). Unreadable or absent files are no
// limit; never throws.
MemoryLimit probe_memory_limit(uint64_t physical_bytes, const MemoryProbeFiles& files = {});
// The same for this machine and process.
MemoryLimit probe_memory_limit();

// The GPU memory a GL driver reports, in the current context: the dedicated
// video memory (GL_NVX_gpu_memory_info) or the free VBO memory
// (GL_ATI_meminfo). nullopt when the driver reports none (llvmpipe, Intel).
struct GpuMemoryInfo {
  uint64_t bytes = 0;
  std::string source;  // "GL_NVX_gpu_memory_info dedicated 80.0 GiB"
};
std::optional<GpuMemoryInfo> query_gpu_memory();

struct Budget {
  uint64_t bytes = 0;
  std::string source;  // "1/16 of physical memory 8.0 GiB", "the chunk cache cap (1/16 of ... is more)"
};

// The default budgets for a memory limit (and the driver's GPU memory, if it
// reported any). Shares of the limit, each capped at the value it has on a
// 16 GiB machine (the defaults before they were derived):
//   GPU chunk meshes    1/8  (cap 2 GiB)   — or 1/2 of the driver's GPU memory (same cap)
//   CPU chunk cache     1/16 (cap 1 GiB)
//   ray / point BVHs    1/16 (cap 1 GiB)
//   clearance cache     1/64 (cap 256 MiB)
// Together at most 17/64 (27 %) of the limit, which leaves the rest for what
// no budget bounds: a frame's working set (A-buffer, images), the decode
// workers' buffers, the allocator's slack and the other processes. Values are
// rounded down to whole MiB (at least 1 MiB where the share allows it).
// An unknown limit (bytes 0) gives the capped values, sourced as such.
struct DefaultBudgets {
  MemoryLimit limit;
  Budget gpu, chunk_cache, ray_bvh, clearance_cache;
};
DefaultBudgets default_budgets(const MemoryLimit& limit, const std::optional<GpuMemoryInfo>& gpu = std::nullopt);
// The GPU share alone (the server derives it on its render thread once the
// context exists, after the others).
Budget default_gpu_budget(const MemoryLimit& limit, const std::optional<GpuMemoryInfo>& gpu);

// "1.5 GiB", "256 MiB", "12 KiB": for sources and help texts.
std::string format_bytes(uint64_t bytes);

}  // namespace vgr
