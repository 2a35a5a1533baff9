// kernel_colormap.comp — the colour map of docs/architecture.md §4 on the GPU; the CPU
// twin is ssdf::distance_color() in ssdf/src/colormap.cpp (keep them equal).
// red (0) -> blue (D) through the hue circle (0 -> 240 degrees, HSV with
// S = V = 1), grey where there is no surface, dark grey where the visible
// object is not queried, near-white where clear (>= D), magenta below the
// safety threshold. Sources: common.glsl, kernel_common.glsl, this file.
layout(local_size_x = 8, local_size_y = 8) in;
layout(rgba8, binding = 2) writeonly uniform image2D u_out_color;
uniform float u_threshold;  // metres, 0 = off

vec3 hue_ramp(float t) {  // t in [0, 1]: hue = 240 t degrees
  float h = clamp(t, 0.0, 1.0) * 4.0;  // sextant units of 60 degrees
  return clamp(vec3(abs(h - 3.0) - 1.0, 2.0 - abs(h - 2.0), 2.0 - abs(h - 4.0)), 0.0, 1.0);
}

void main() {
  ivec2 o = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(o, u_size))) return;
  float d = imageLoad(u_out_distance, o).r;
  uint vis = texelFetch(u_vis_id, o + ivec2(u_guard), 0).r;
  vec3 c;
  if (isnan(d)) c = vis == 0u ? vec3(128.0) : vec3(64.0);
  else if (isinf(d) || d >= u_radius) c = vec3(235.0);
  else if (u_threshold > 0.0 && d < u_threshold) c = vec3(255.0, 0.0, 255.0);
  else c = floor(hue_ramp(d / u_radius) * 255.0 + 0.5);
  imageStore(u_out_color, o, vec4(c / 255.0, 1.0));
}
