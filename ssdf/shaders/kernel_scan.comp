// kernel_scan.comp — exclusive prefix sum of uint arrays, in place.
// SCAN_BLOCK: each work group scans 1024 elements (4 per invocation, a
// Hillis-Steele scan over the 256 partial sums in shared memory) and writes
// the block total to scan_sums; SCAN_ADD adds the scanned block totals back.
// The C++ side recurses over the totals (ssdf/src/kernels_grid.cpp).
layout(local_size_x = 256) in;
layout(std430, binding = 14) buffer ScanData { uint scan_data[]; };
layout(std430, binding = 15) buffer ScanSums { uint scan_sums[]; };
uniform uint u_count;

#ifdef SCAN_BLOCK
shared uint s_sum[256];
void main() {
  uint lid = gl_LocalInvocationID.x;
  uint base = gl_WorkGroupID.x * 1024u + lid * 4u;
  uint v[4];
  uint local_sum = 0u;
  for (uint k = 0u; k < 4u; ++k) {
    uint i = base + k;
    v[k] = i < u_count ? scan_data[i] : 0u;
    local_sum += v[k];
  }
  s_sum[lid] = local_sum;
  barrier();
  for (uint off = 1u; off < 256u; off <<= 1u) {
    uint t = lid >= off ? s_sum[lid - off] : 0u;
    barrier();
    s_sum[lid] += t;
    barrier();
  }
  uint run = s_sum[lid] - local_sum;
  for (uint k = 0u; k < 4u; ++k) {
    uint i = base + k;
    if (i < u_count) scan_data[i] = run;
    run += v[k];
  }
  if (lid == 255u) scan_sums[gl_WorkGroupID.x] = s_sum[255];
}
#else
void main() {
  uint i = gl_GlobalInvocationID.x;
  if (i < u_count) scan_data[i] += scan_sums[i / 1024u];
}
#endif
