// Lambert shading of the server's colour image from depth-derived normals:
// the arithmetic of client/src/shade.cpp (client/shade.hpp), so the page and
// the GLFW viewer show the same picture (docs/architecture.md §11).
export function shadeLambert(rgba, depth, cam, ambient = 0.35, light = [-0.35, 0.45, 1.0]) {
  const w = cam.width, h = cam.height;
  const t = Math.tan((cam.fov_y_deg * Math.PI) / 360);
  const aspect = w / h;
  const sx = (2 * t * aspect) / w, sy = (2 * t) / h;
  const ll = Math.hypot(light[0], light[1], light[2]);
  const lx = light[0] / ll, ly = light[1] / ll, lz = light[2] / ll;
  const has = (x, y) => x >= 0 && y >= 0 && x < w && y < h && Number.isFinite(depth[y * w + x]);
  const px = (x, y) => ((x + 0.5) * sx - t * aspect) * depth[y * w + x];
  const py = (x, y) => (t - (y + 0.5) * sy) * depth[y * w + x];
  const side = (x, y, dx, dy, out) => {
    const a = has(x + dx, y + dy), b = has(x - dx, y - dy);
    if (!a && !b) return false;
    const z = depth[y * w + x];
    const useA = a && (!b || Math.abs(depth[(y + dy) * w + x + dx] - z) <= Math.abs(depth[(y - dy) * w + x - dx] - z));
    const [x1, y1, x0, y0] = useA ? [x + dx, y + dy, x, y] : [x, y, x - dx, y - dy];
    out[0] = px(x1, y1) - px(x0, y0);
    out[1] = py(x1, y1) - py(x0, y0);
    out[2] = -depth[y1 * w + x1] + depth[y0 * w + x0];
    return true;
  };
  const du = [0, 0, 0], dv = [0, 0, 0];
  for (let y = 0; y < h; ++y)
    for (let x = 0; x < w; ++x) {
      if (!has(x, y)) continue;
      let lambert = 1;
      if (side(x, y, 1, 0, du) && side(x, y, 0, 1, dv)) {
        // dv x du faces the camera (+x right, +y down the rows)
        let nx = dv[1] * du[2] - dv[2] * du[1], ny = dv[2] * du[0] - dv[0] * du[2], nz = dv[0] * du[1] - dv[1] * du[0];
        const nl = Math.hypot(nx, ny, nz);
        if (nl > 0 && Number.isFinite(nl)) {
          nx /= nl; ny /= nl; nz /= nl;
          const z = depth[y * w + x];
          if (nx * px(x, y) + ny * py(x, y) - nz * z > 0) { nx = -nx; ny = -ny; nz = -nz; }
          lambert = Math.max(0, nx * lx + ny * ly + nz * lz);
        }
      }
      const f = ambient + (1 - ambient) * lambert;
      const i = (y * w + x) * 4;
      rgba[i] = Math.round(Math.min(255, rgba[i] * f));
      rgba[i + 1] = Math.round(Math.min(255, rgba[i + 1] * f));
      rgba[i + 2] = Math.round(Math.min(255, rgba[i + 2] * f));
    }
}
