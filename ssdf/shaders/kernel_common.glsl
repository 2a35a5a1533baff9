// kernel_common.glsl — shared by every distance kernel (listed after
// common.glsl). Definitions: docs/architecture.md §2. C++ side: ssdf/src/kernels.cpp.
//
// Bindings used here (the numbers: ssdf/shader_interface.hpp; the fragment
// pool: common.glsl):
//   SSBO_ID_SETS   query bitset words [0, u_query_words), environment
//                  bitset words [u_env_base, u_env_base + u_env_words)
//   IMAGE_DISTANCE R32F, IMAGE_NEAREST_ID R32UI (camera pixels)
//   UNIT_VISIBLE_DEPTH / _ID / _NORMAL: R32F / R32UI / RGBA32F
//                  (buffer pixels, guard band included)
//   IMAGE_RESUME_STATE RGBA32UI (camera pixels), SSBO_PASS_COUNTERS
//   IMAGE_NEAREST_POINT RGBA32F (camera pixels): view-space point P(f) of
//                  the minimising fragment (w = 1; NaN where none) — kept with
//                  the running minimum so that kernel_subpixel.comp can refine
//                  around it and clients get a witness point
//                  (DistanceKernels::nearest_point)
//
// Why passes (llvmpipe): gallivm caps the loop iterations of one shader
// invocation at LP_MAX_TGSI_LOOP_ITERATIONS = 65535, "shared between every
// loop" (gallivm/lp_bld_limits.h); past that every loop exits silently and
// the result is truncated. So each heavy kernel is one flat loop that does a
// bounded piece of work per iteration (a cell test, a sample, or a chunk of
// up to 8 fragments), stops after u_budget iterations, saves where it is in
// u_state (w = 0) and counts itself unfinished; the next pass (u_resume)
// continues from there with the partial minimum kept in the output images.
// With a single loop the SIMD batch iterates max-over-lanes times; the
// count is shared by all the batches of a work group (docs/driver-notes.md),
// hence u_budget = 4000 on llvmpipe. The canary below detects any loop that
// still hit the cap (the C++ side then refuses the result).

layout(std430, binding = SSBO_ID_SETS) readonly buffer IdSets { uint id_sets[]; };
uniform uint u_query_words;   // 0 = every visible object is queried
uniform uint u_env_words;     // 0 = every other object is environment
uniform uint u_env_base;

layout(r32f, binding = IMAGE_DISTANCE) uniform image2D u_out_distance;
layout(r32ui, binding = IMAGE_NEAREST_ID) uniform uimage2D u_out_nearest;
layout(rgba32f, binding = IMAGE_NEAREST_POINT) uniform image2D u_out_point;

layout(binding = UNIT_VISIBLE_DEPTH) uniform sampler2D u_vis_depth;
layout(binding = UNIT_VISIBLE_ID) uniform usampler2D u_vis_id;
layout(binding = UNIT_VISIBLE_NORMAL) uniform sampler2D u_vis_normal;

uniform float u_radius;   // D, metres
uniform float u_near;     // near plane, metres
uniform bool u_refine;    // min-combine with what the output images hold
uniform uint u_frame;     // RNG seed / Halton offset
uniform int u_samples;    // samples (random, halton) or directions (cone)

uniform uint u_budget;     // loop iterations per invocation per pass
uniform bool u_resume;     // pass > 0: continue from u_state
uniform int u_two;         // 2, unknown to the compiler: the canary's trip count
layout(rgba32ui, binding = IMAGE_RESUME_STATE) uniform uimage2D u_state;  // w = 1: done (cleared to done before pass 0)
layout(std430, binding = SSBO_PASS_COUNTERS) buffer PassCounters {  // C++ twin: ssdf::PassCounters
  uint pass_unfinished;    // invocations that ran out of budget this pass
  uint pass_truncated;     // invocations whose loops hit the driver's cap
};

// Macros, not const floats: a bit cast is a constant expression for Mesa but
// not for glslang, which validates every kernel at build time.
#define kInf uintBitsToFloat(0x7f800000u)
#define kNaN uintBitsToFloat(0x7fc00000u)

bool bit_set(uint base, uint words, uint id) {
  uint w = id >> 5u;
  return w < words && (id_sets[base + w] & (1u << (id & 31u))) != 0u;
}
bool in_query(uint id) { return u_query_words == 0u || bit_set(0u, u_query_words, id); }
bool in_env(uint id) { return u_env_words == 0u || bit_set(u_env_base, u_env_words, id); }

// P(f): the view-space point of a fragment (pixel centre, linear depth).
// The same formula as view_position() in common.glsl, written out with
// `precise` so that every kernel (and the grid's binning pass, which stores
// P) produces bit-identical points and distances: the exactness contract
// "grid == exact-image" is checked bit for bit by the tests.
vec3 frag_point(vec2 pixel, float z) {
  precise vec2 ndc = (pixel + 0.5 - float(u_guard)) / vec2(u_size) * 2.0 - 1.0;
  precise vec3 v = vec3(ndc.x * z * u_tan_half_fov_y * u_aspect, ndc.y * z * u_tan_half_fov_y, -z);
  return v;
}
float point_distance(vec3 a, vec3 b) {
  precise vec3 d = a - b;
  precise float l = sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
  return l;
}

// The running minimum. Ties on the distance go to the smaller id, then to
// the point (a total order on z, y, x), so the result — point included —
// does not depend on the order fragments are visited in (grid vs
// exact-image). best starts at D: a candidate must be strictly nearer.
struct Best {
  float d;
  uint id;
  vec3 q;  // P(f) of the minimising fragment
};
Best best_init() { return Best(u_radius, 0u, vec3(0.0)); }
bool point_before(vec3 a, vec3 b) {
  if (a.z != b.z) return a.z < b.z;
  if (a.y != b.y) return a.y < b.y;
  return a.x < b.x;
}
void consider(inout Best b, float d, uint id, vec3 q) {
  if (d < b.d || (d == b.d && (id < b.id || (id == b.id && point_before(q, b.q))))) {
    b.d = d;
    b.id = id;
    b.q = q;
  }
}

// The visible point of output pixel o (buffer pixel o + guard). Writes the
// NaN result itself and returns false when there is nothing to compute.
struct Visible {
  ivec2 pix;  // buffer pixel
  float z;    // linear depth
  uint id;    // A(x)
  vec3 p;     // p(x), view space
};
bool begin_pixel(ivec2 o, out Visible v) {
  v.pix = o + ivec2(u_guard);
  v.z = texelFetch(u_vis_depth, v.pix, 0).r;
  v.id = texelFetch(u_vis_id, v.pix, 0).r;
  v.p = vec3(0.0);
  if (v.id == 0u || !(v.z < kInf) || !in_query(v.id)) {
    imageStore(u_out_distance, o, vec4(kNaN));
    imageStore(u_out_nearest, o, uvec4(0u));
    imageStore(u_out_point, o, vec4(kNaN));
    return false;
  }
  v.p = frag_point(vec2(v.pix), v.z);
  return true;
}

// Canary: a loop of u_two iterations runs only once if the driver's loop
// cap is already spent (see the header).
void check_loop_cap() {
  int n = 0;
  for (int i = 0; i < u_two; ++i) ++n;
  if (n != u_two) atomicAdd(pass_truncated, 1u);
}

// The running minimum to start from: the previous frame's (refinement) or
// the previous pass's (resume) value where there is one, else D. Starting
// below D only sharpens early exits; the final minimum is the same.
Best best_start(ivec2 o) {
  Best b = best_init();
  if (u_refine || u_resume) {
    float pd = imageLoad(u_out_distance, o).r;
    uint pid = imageLoad(u_out_nearest, o).r;
    if (pd < b.d) {
      b.d = pd;
      b.id = pid;
      b.q = imageLoad(u_out_point, o).xyz;
    }
  }
  return b;
}

// Writes d (+inf if nothing nearer than D) and its id (with refinement the
// previous frame's value is already in b: best_start).
void write_best(ivec2 o, Best b) {
  vec4 q = vec4(b.q, 1.0);
  if (!(b.d < u_radius)) {
    b.d = kInf;
    b.id = 0u;
    q = vec4(kNaN);
  }
  imageStore(u_out_distance, o, vec4(b.d));
  imageStore(u_out_nearest, o, uvec4(b.id));
  imageStore(u_out_point, o, q);
}
void finish_pixel(ivec2 o, Best b) {
  write_best(o, b);
  check_loop_cap();
}
// Out of budget: keep the partial minimum and where to continue.
void suspend_pixel(ivec2 o, Best b, uvec3 state) {
  write_best(o, b);
  imageStore(u_state, o, uvec4(state, 0u));
  atomicAdd(pass_unfinished, 1u);
  check_loop_cap();
}
// On resume: false if the pixel finished in an earlier pass.
bool resume_state(ivec2 o, out uvec3 state) {
  state = uvec3(0u);
  if (!u_resume) return true;
  uvec4 s = imageLoad(u_state, o);
  state = s.xyz;
  return s.w == 0u;
}

// Fragments [i, min(i + 8, end)) of buffer pixel q against p, unrolled so
// that one loop iteration covers eight fragments (the loop cap counts
// iterations, not work).
#define KC_SCAN1(K)                                                                 \
  if (i + (K) < end) {                                                               \
    Fragment f = load_fragment(i + (K));                                             \
    uint id = f.id_flags & kObjectIdMask;                                            \
    if (id != own_id && in_env(id)) {                                               \
      vec3 P = frag_point(qf, f.depth);                                              \
      consider(b, point_distance(p, P), id, P);                                      \
    }                                                                                \
  }
void scan_chunk(ivec2 q, uint i, uint end, vec3 p, uint own_id, inout Best b) {
  vec2 qf = vec2(q);
  KC_SCAN1(0u) KC_SCAN1(1u) KC_SCAN1(2u) KC_SCAN1(3u) KC_SCAN1(4u) KC_SCAN1(5u) KC_SCAN1(6u) KC_SCAN1(7u)
}

bool inside_buffer(ivec2 q) { return all(greaterThanEqual(q, ivec2(0))) && all(lessThan(q, u_buffer_size)); }

// Hash RNG (PCG, O'Neill 2014; the hash form of Jarzynski & Olano 2020).
uint pcg_hash(uint v) {
  uint state = v * 747796405u + 2891336453u;
  uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
  return (word >> 22u) ^ word;
}
float rng_unit(inout uint state) {
  state = pcg_hash(state);
  return float(state >> 8u) * (1.0 / 16777216.0);  // [0, 1)
}

// Radical inverse in base 2 and 3 (Halton 1964).
float radical_inverse2(uint i) { return float(bitfieldReverse(i)) * 2.3283064365386963e-10; }
// Base 3 without a loop (loops count against the driver's cap): 20 digits
// cover every uint below 3^20 ~ 3.5e9.
#define RI3_DIGIT \
  f *= (1.0 / 3.0);  \
  r += f * float(i % 3u); \
  i /= 3u;
float radical_inverse3(uint i) {
  float f = 1.0, r = 0.0;
  RI3_DIGIT RI3_DIGIT RI3_DIGIT RI3_DIGIT RI3_DIGIT RI3_DIGIT RI3_DIGIT RI3_DIGIT RI3_DIGIT RI3_DIGIT
  RI3_DIGIT RI3_DIGIT RI3_DIGIT RI3_DIGIT RI3_DIGIT RI3_DIGIT RI3_DIGIT RI3_DIGIT RI3_DIGIT RI3_DIGIT
  return r;
}
