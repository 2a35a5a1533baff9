#!/usr/bin/env python3
"""The browser page served by ssdfd --http (docs/architecture.md §11), in a real
headless Chromium driven by Selenium, against a real ssdfd: on the generated
factory (its cameras/default.json) and on an imported glTF model without a
camera (the server's view framing the bounds). Checks: a non-blank shaded
image with the legend within seconds (the surface pixels darker than the
server's colours, none lighter, the legend rows unchanged); the hover read-out gives the distance and
nearest object ssdf-client render gives for that camera and pixel; dragging
changes the camera and the image; a clearance row click moves the camera;
the BCF download is a valid zip. Screenshots go to the log folder (argv[2]).

Usage: test_page.py BIN_DIR LOG_DIR [TESTMODELS_DIR]. Exit 77 (CTest skip)
only when chromium or chromedriver is absent."""
import json, os, shutil, struct, subprocess, sys, tempfile, time, zipfile, io

BIN, LOG = sys.argv[1], sys.argv[2]
MODELS = sys.argv[3] if len(sys.argv) > 3 else "/usr/share/assimp/models"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
if not (shutil.which("chromium") and os.path.exists(CHROMEDRIVER)):
    print("skip: chromium / chromedriver not installed (scripts/install-deps.sh installs them)")
    sys.exit(77)
from selenium import webdriver  # Debian python3-selenium
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.action_chains import ActionChains

os.makedirs(LOG, exist_ok=True)
work = tempfile.mkdtemp(prefix="ssdf-web-")


def run(*args):
    r = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"{args}: {r.stderr}"
    return r.stdout


def npy(path):
    """float32/uint32 .npy (the render outputs) -> (shape, flat list)."""
    with open(path, "rb") as f:
        data = f.read()
    hlen = struct.unpack("<H", data[8:10])[0]
    header = data[10:10 + hlen].decode()
    shape = tuple(int(x) for x in header.split("'shape': (")[1].split(")")[0].split(",") if x.strip())
    code = "f" if "<f4" in header else "I"
    n = shape[0] * shape[1]
    return shape, struct.unpack(f"<{n}{code}", data[10 + hlen:10 + hlen + 4 * n])


class Server:
    def __init__(self, scene):
        self.p = subprocess.Popen([f"{BIN}/ssdfd", "--scene", scene, "--listen", "127.0.0.1:0", "--http", "127.0.0.1:0"],
                                  stdout=subprocess.PIPE, stderr=open(f"{LOG}/ssdfd.log", "a"), text=True)
        self.tcp = self.url = None
        while not (self.tcp and self.url):
            line = self.p.stdout.readline()
            assert line, "ssdfd exited before listening"
            if line.startswith("ssdfd: listening on 127.0.0.1:"):
                self.tcp = line.split()[-1]
            if line.startswith("ssdfd: page at "):
                self.url = line.split()[-1]

    def stop(self):
        self.p.terminate()
        self.p.wait(timeout=30)


def browser():
    o = webdriver.ChromeOptions()
    for a in ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1100,900"]:
        o.add_argument(a)
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=o)


def wait(d, js, timeout=30, what="condition"):
    t0 = time.time()
    while time.time() - t0 < timeout:
        v = d.execute_script(js)
        if v:
            return v
        time.sleep(0.1)
    status = d.execute_script("return document.getElementById('status').textContent")
    raise AssertionError(f"timed out after {timeout} s waiting for {what}; page status: {status}")


def image_stats(d):
    """Distinct colours of the image rows and whether legend rows exist below them."""
    return d.execute_script("""
      const c = document.getElementById('image'), f = window.ssdf.frame;
      const px = c.getContext('2d').getImageData(0, 0, f.width, f.height).data;
      const colours = new Set();
      for (let i = 0; i < px.length; i += 4 * 97) colours.add(px[i] << 16 | px[i+1] << 8 | px[i+2]);
      let sum = 0; for (let i = 0; i < px.length; i += 4 * 31) sum += px[i] + px[i+1] * 3 + px[i+2] * 7;
      return {colours: colours.size, legend_rows: c.height - f.height, checksum: sum};""")


def check_scene(name, scene, expect_camera_source):
    srv = Server(scene)
    d = browser()
    try:
        t0 = time.time()
        d.get(srv.url)
        wait(d, "return window.ssdf && window.ssdf.frame && window.ssdf.frame.complete", 40, "a complete frame")
        first_s = time.time() - t0
        st = image_stats(d)
        print(f"{name}: first complete frame after {first_s:.1f} s, {st['colours']} colours, legend {st['legend_rows']} rows")
        assert st["colours"] > 20, f"{name}: image looks blank ({st['colours']} colours)"
        assert st["legend_rows"] > 10, f"{name}: no legend rows below the image"
        # Shaded: the image rows are the server's colours times a factor <= 1
        # (most surface pixels darker), the legend rows below are the server's own.
        sh = d.execute_async_script("""
          const done = arguments[0], f = window.ssdf.frame, c = document.getElementById('image');
          const shown = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;  // with f, same task
          createImageBitmap(new Blob([f.png], {type: 'image/png'})).then((b) => {
            const o = document.createElement('canvas'); o.width = b.width; o.height = b.height;
            const x = o.getContext('2d'); x.drawImage(b, 0, 0);
            const raw = x.getImageData(0, 0, b.width, b.height).data, n = f.width * f.height;
            let darker = 0, lighter = 0, legend_diff = 0, surface = 0;
            for (let i = 0; i < n; ++i) if (Number.isFinite(f.depth[i])) surface++;
            for (let i = 0; i < 4 * n; i += 4) {
              const s = shown[i] + shown[i + 1] + shown[i + 2], r = raw[i] + raw[i + 1] + raw[i + 2];
              if (s < r) darker++; else if (s > r) lighter++;
            }
            for (let i = 4 * n; i < raw.length; ++i) if (raw[i] !== shown[i]) legend_diff++;
            done({darker, lighter, legend_diff, surface, same_size: raw.length === shown.length});
          });""")
        print(f"{name}: shading: {sh}")
        assert sh["same_size"] and sh["lighter"] == 0 and sh["legend_diff"] == 0, f"{name}: not the server's colours shaded: {sh}"
        assert sh["surface"] > 1000 and sh["darker"] > sh["surface"] // 2, f"{name}: too few surface pixels shaded: {sh}"
        src = d.execute_script("return window.ssdf.scene.default_camera_source")
        assert src == expect_camera_source, f"{name}: default camera from {src!r}, expected {expect_camera_source!r}"
        d.save_screenshot(f"{LOG}/{name}-loaded.png")

        # Hover a pixel with a surface and a finite distance; compare with ssdf-client render.
        cam = d.execute_script("return window.ssdf.frame.camera")
        px = d.execute_script("""
          const f = window.ssdf.frame; let best = -1;
          for (let y = f.height * 0.3 | 0; y < f.height * 0.7 && best < 0; y += 3)
            for (let x = f.width * 0.3 | 0; x < f.width * 0.7; x += 3) {
              const i = y * f.width + x;
              if (Number.isFinite(f.distance[i]) && f.nearest[i] && f.visible[i]) { best = i; break; }
            }
          return best;""")
        assert px >= 0, f"{name}: no pixel with a finite distance in the middle of the view"
        x, y = px % cam["width"], px // cam["width"]
        img = d.find_element("id", "image")
        rect = d.execute_script("const r = arguments[0].getBoundingClientRect(); return [r.width, r.height];", img)
        ActionChains(d).move_to_element_with_offset(img, int(x - rect[0] // 2), int(y - rect[1] // 2)).perform()
        hover = wait(d, f"const h = window.ssdf.hover; return h && Math.abs(h.x - {x}) <= 1 && Math.abs(h.y - {y}) <= 1 ? h : null",
                     5, "hover")
        x, y = hover["x"], hover["y"]  # the pixel the pointer landed on
        text = d.find_element("id", "hover").text
        cam_file = f"{work}/{name}-cam.json"
        with open(cam_file, "w") as f:
            json.dump({k: cam[k] for k in ["position", "target", "up", "fov_y_deg", "near", "far", "width", "height"]}, f)
        out = f"{work}/{name}-render"
        settings = d.execute_script("return {k: document.getElementById('kernel').value, D: document.getElementById('radius').value}")
        run(f"{BIN}/ssdf-client", "--server", srv.tcp, "render", "--camera", cam_file, "--kernel", settings["k"],
            "--radius", settings["D"], "--out", out)
        _, dist = npy(f"{out}/distance.npy")
        _, near = npy(f"{out}/nearest_id.npy")
        names = {o["id"]: o["name"] for o in d.execute_script("return window.ssdf.scene.objects")}
        i = y * cam["width"] + x
        assert abs(dist[i] - hover["distance"]) <= 1e-5 + 1e-4 * abs(dist[i]), \
            f"{name}: page says {hover['distance']} m at ({x},{y}), ssdf-client render {dist[i]} m"
        assert near[i] == hover["nearest"], f"{name}: nearest {hover['nearest']} vs ssdf-client {near[i]}"
        assert names[near[i]] in text and names[hover["visible"]] in text, f"{name}: read-out {text!r}"
        print(f"{name}: hover ({x},{y}) {text} == ssdf-client render ({dist[i]*1000:.2f} mm, {names[near[i]]})")

        # Drag: the camera and the image change.
        before_pos = d.execute_script("return window.ssdf.camera.position.slice()")
        gen = d.execute_script("return window.ssdf.shownGeneration")
        ActionChains(d).move_to_element(img).click_and_hold().move_by_offset(60, 10).move_by_offset(20, 0).release().perform()
        wait(d, f"return window.ssdf.shownGeneration > {gen} && window.ssdf.frame.complete", 40, "a frame after the drag")
        after_pos = d.execute_script("return window.ssdf.camera.position")
        assert before_pos != after_pos, f"{name}: drag did not move the camera"
        st2 = image_stats(d)
        assert st2["checksum"] != st["checksum"], f"{name}: image unchanged after the drag"
        d.save_screenshot(f"{LOG}/{name}-dragged.png")

        # Clearance: model-wide report, a row click moves the camera to the pair.
        d.find_element("id", "model").click()
        wait(d, "return document.querySelectorAll('#pairs tbody tr').length > 0 && window.ssdf.modelRows", 40, "clearance rows")
        row = d.execute_script("return window.ssdf.rows[0]")
        d.find_element("css selector", "#pairs tbody tr").click()
        tgt = d.execute_script("return window.ssdf.camera.target")
        mid = [(a + b) / 2 for a, b in zip(row["witness_a"], row["witness_b"])]
        assert max(abs(p - q) for p, q in zip(tgt, mid)) < 1e-4, f"{name}: row click looks at {tgt}, pair at {mid}"
        wait(d, "return window.ssdf.frame.complete && window.ssdf.shownGeneration === window.ssdf.generation", 40, "the pair's frame")
        d.save_screenshot(f"{LOG}/{name}-pair.png")

        # BCF: a valid zip with a topic per row.
        d.find_element("id", "bcf").click()
        data = wait(d, "return window.ssdf.lastBcf ? Array.from(window.ssdf.lastBcf) : null", 10, "the BCF file")
        z = zipfile.ZipFile(io.BytesIO(bytes(data)))
        assert z.testzip() is None, f"{name}: BCF zip has a bad member"
        members = z.namelist()
        assert "bcf.version" in members and any(m.endswith("/markup.bcf") for m in members), members
        with open(f"{LOG}/{name}.bcfzip", "wb") as f:
            f.write(bytes(data))
        print(f"{name}: BCF {len(members)} files, {len(data)} bytes; {len(d.execute_script('return window.ssdf.rows'))} rows")
        severe = [l for l in d.get_log("browser") if l["level"] == "SEVERE" and "favicon" not in l["message"]]
        assert not severe, f"{name}: browser errors {severe}"
    finally:
        d.quit()
        srv.stop()


factory = f"{work}/factory"
run(f"{BIN}/ssdf-data", "generate-factory", "--out", factory, "--triangles", "60000", "--seed", "3")
check_scene("factory", factory, "package")
engine = f"{work}/engine"
run(f"{BIN}/ssdf-data", "import", f"{MODELS}/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb", "--out", engine)
assert not os.path.exists(f"{engine}/cameras/default.json")
check_scene("engine", engine, "bounds")
print(f"screenshots in {LOG}")
shutil.rmtree(work, ignore_errors=True)
print("1 passed, 0 failed")
