// prefix_sum.comp — work-efficient exclusive prefix sum (Blelloch 1990;
// GPU Gems 3 ch. 39, Harris et al.), in place, 1024 elements per work group
// (256 threads x 4 serial elements, then an up-/down-sweep in shared memory).
// Large arrays: SCAN_BLOCK writes each group's total to `sums`, the host scans
// `sums` recursively, SCAN_ADD adds the scanned totals back.
// After abuffer_common.glsl with ABUF_STATUS. The one scan of ssdf: the
// A-buffer's offsets and the grid kernel's bucket offsets (src/prefix_sum.hpp).
layout(local_size_x = 256) in;

layout(std430, binding = SSBO_SCAN_DATA) buffer ScanData { uint data[]; };
layout(std430, binding = SSBO_SCAN_SUMS) buffer ScanSums { uint sums[]; };
uniform uint u_count;       // elements in data
uniform uint u_write_sums;  // SCAN_BLOCK: 1 = store group totals
uniform uint u_track_max;   // SCAN_BLOCK: 1 = atomicMax of the inputs into ST_MAX_COUNT
uniform uint u_groups;      // real groups; a 2-D dispatch has spare ones at the end

const uint kThreads = 256u;
shared uint s_scan[kThreads];
shared uint s_max;

// 2-D dispatch when there are more than GL_MAX_COMPUTE_WORK_GROUP_COUNT groups.
uint group_index() { return gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x; }

#ifdef SCAN_BLOCK
void main() {
  uint g = group_index();
  if (g >= u_groups) return;  // uniform per group: no barrier is skipped by part of a group
  uint t = gl_LocalInvocationID.x;
  uint base = g * (4u * kThreads) + 4u * t;
  if (t == 0u) s_max = 0u;
  uint v[4];
  uint sum = 0u, mx = 0u;
  for (uint k = 0u; k < 4u; ++k) {
    uint i = base + k;
    uint x = i < u_count ? data[i] : 0u;
    v[k] = sum;
    sum += x;
    mx = max(mx, x);
  }
  s_scan[t] = sum;
  barrier();
  if (u_track_max != 0u) atomicMax(s_max, mx);
  // Up-sweep (reduce).
  uint offset = 1u;
  for (uint d = kThreads >> 1; d > 0u; d >>= 1) {
    barrier();
    if (t < d) {
      uint ai = offset * (2u * t + 1u) - 1u;
      uint bi = offset * (2u * t + 2u) - 1u;
      s_scan[bi] += s_scan[ai];
    }
    offset <<= 1;
  }
  barrier();
  uint total = s_scan[kThreads - 1u];
  barrier();
  if (t == 0u) s_scan[kThreads - 1u] = 0u;
  // Down-sweep.
  for (uint d = 1u; d < kThreads; d <<= 1) {
    offset >>= 1;
    barrier();
    if (t < d) {
      uint ai = offset * (2u * t + 1u) - 1u;
      uint bi = offset * (2u * t + 2u) - 1u;
      uint tmp = s_scan[ai];
      s_scan[ai] = s_scan[bi];
      s_scan[bi] += tmp;
    }
  }
  barrier();
  uint prefix = s_scan[t];
  for (uint k = 0u; k < 4u; ++k) {
    uint i = base + k;
    if (i < u_count) data[i] = prefix + v[k];
  }
  if (t == 0u) {
    if (u_write_sums != 0u) sums[g] = total;
    if (u_track_max != 0u) atomicMax(abuf_status[ST_MAX_COUNT], s_max);
  }
}
#endif

#ifdef SCAN_ADD
void main() {
  uint g = group_index();
  if (g >= u_groups) return;
  uint add = sums[g];
  uint base = g * (4u * kThreads) + 4u * gl_LocalInvocationID.x;
  for (uint k = 0u; k < 4u; ++k) {
    uint i = base + k;
    if (i < u_count) data[i] += add;
  }
}
#endif
