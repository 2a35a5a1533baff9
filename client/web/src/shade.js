// Lambert shading of the server's colour image from depth-derived normals:
// the arithmetic of client/src/shade.cpp (client/shade.hpp), so the page and
// the GLFW viewer show the same picture (docs/architecture.md §11).
//
// Split in two so the page can compute the factors from the depth while the
// browser decodes the PNG (createImageBitmap decodes off the main thread),
// and written without per-pixel closures or arrays: this runs on every frame
// and sits on the latency the page adds (bench/web_latency.py).

// depth: Float32Array w*h (linear view depth, non-finite = no surface) ->
// Float64Array w*h of factors ambient + (1 - ambient) max(0, n·l); 1 where
// there is no surface (the pixel keeps its colour).
export function lambertFactors(depth, cam, ambient = 0.35, light = [-0.35, 0.45, 1.0]) {
  const w = cam.width, h = cam.height;
  const t = Math.tan((cam.fov_y_deg * Math.PI) / 360);
  const aspect = w / h;
  const sx = (2 * t * aspect) / w, sy = (2 * t) / h;
  const ll = Math.hypot(light[0], light[1], light[2]);
  const lx = light[0] / ll, ly = light[1] / ll, lz = light[2] / ll;
  // View-space point of pixel (x, y) at depth z: (cx[x] z, cy[y] z, -z).
  const cx = new Float64Array(w), cy = new Float64Array(h);
  for (let x = 0; x < w; ++x) cx[x] = (x + 0.5) * sx - t * aspect;
  for (let y = 0; y < h; ++y) cy[y] = t - (y + 0.5) * sy;
  const out = new Float64Array(w * h).fill(1);  // float64: the factor the colour is rounded with
  const fin = Number.isFinite;
  for (let y = 0; y < h; ++y) {
    const row = y * w;
    for (let x = 0; x < w; ++x) {
      const i = row + x;
      const z = depth[i];
      if (!fin(z)) continue;
      const X = cx[x] * z, Y = cy[y] * z;
      // One-sided differences towards the neighbour of nearer depth, so a
      // silhouette does not bend the normal of the surface in front.
      // du: along +x.
      const ra = x + 1 < w && fin(depth[i + 1]), rb = x > 0 && fin(depth[i - 1]);
      if (!ra && !rb) continue;  // no tangent: lambert 1, factor 1
      let dux, duy, duz;
      if (ra && (!rb || Math.abs(depth[i + 1] - z) <= Math.abs(depth[i - 1] - z))) {
        const z1 = depth[i + 1];
        dux = cx[x + 1] * z1 - X; duy = cy[y] * z1 - Y; duz = -z1 + z;
      } else {
        const z0 = depth[i - 1];
        dux = X - cx[x - 1] * z0; duy = Y - cy[y] * z0; duz = -z + z0;
      }
      // dv: along +y (down the rows).
      const da = y + 1 < h && fin(depth[i + w]), db = y > 0 && fin(depth[i - w]);
      if (!da && !db) continue;
      let dvx, dvy, dvz;
      if (da && (!db || Math.abs(depth[i + w] - z) <= Math.abs(depth[i - w] - z))) {
        const z1 = depth[i + w];
        dvx = cx[x] * z1 - X; dvy = cy[y + 1] * z1 - Y; dvz = -z1 + z;
      } else {
        const z0 = depth[i - w];
        dvx = X - cx[x] * z0; dvy = Y - cy[y - 1] * z0; dvz = -z + z0;
      }
      // dv x du faces the camera (+x right, +y down the rows)
      let nx = dvy * duz - dvz * duy, ny = dvz * dux - dvx * duz, nz = dvx * duy - dvy * dux;
      const nl = Math.sqrt(nx * nx + ny * ny + nz * nz);
      let lambert = 1;
      if (nl > 0 && fin(nl)) {
        nx /= nl; ny /= nl; nz /= nl;
        if (nx * X + ny * Y - nz * z > 0) { nx = -nx; ny = -ny; nz = -nz; }  // the visible side faces the camera
        lambert = Math.max(0, nx * lx + ny * ly + nz * lz);
      }
      out[i] = ambient + (1 - ambient) * lambert;
    }
  }
  return out;
}

// Multiplies the first factors.length pixels of rgba (the image rows; the
// legend rows below keep their colours) by the factors.
export function applyFactors(rgba, factors) {
  for (let i = 0, j = 0; i < factors.length; ++i, j += 4) {
    const f = factors[i];
    if (f === 1) continue;
    rgba[j] = Math.round(Math.min(255, rgba[j] * f));
    rgba[j + 1] = Math.round(Math.min(255, rgba[j + 1] * f));
    rgba[j + 2] = Math.round(Math.min(255, rgba[j + 2] * f));
  }
}

export function shadeLambert(rgba, depth, cam, ambient = 0.35, light = [-0.35, 0.45, 1.0]) {
  applyFactors(rgba, lambertFactors(depth, cam, ambient, light));
}
