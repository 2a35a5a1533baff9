#!/usr/bin/env python3
"""Render latency seen by the browser page (request -> shaded image on the
canvas, over the WebSocket) vs ssdf-client render (request -> files written,
over TCP) for the same request: the scene's default camera, grid kernel, D = 1,
the same outputs, 400x400 (docs/architecture.md §11). Prints a table.

Usage: web_latency.py BIN_DIR SCENE [N]   (needs chromium, chromedriver, python3-selenium)"""
import json, statistics, subprocess, sys, tempfile, time
from selenium import webdriver
from selenium.webdriver.chrome.service import Service

BIN, SCENE = sys.argv[1], sys.argv[2]
N = int(sys.argv[3]) if len(sys.argv) > 3 else 10
p = subprocess.Popen([f"{BIN}/ssdfd", "--scene", SCENE, "--listen", "127.0.0.1:0", "--http", "127.0.0.1:0"],
                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
tcp = url = None
while not (tcp and url):
    line = p.stdout.readline()
    if line.startswith("ssdfd: listening on 127.0.0.1:"): tcp = line.split()[-1]
    if line.startswith("ssdfd: page at "): url = line.split()[-1]
o = webdriver.ChromeOptions()
for a in ["--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1100,900"]: o.add_argument(a)
d = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=o)
try:
    d.get(url + "#refine=0")
    d.execute_script("document.getElementById('refine').value = 0")
    t0 = time.time()
    while not d.execute_script("return window.ssdf.frame && window.ssdf.frame.complete"):
        assert time.time() - t0 < 60; time.sleep(0.1)
    cam = d.execute_script("return window.ssdf.frame.camera")
    work = tempfile.mkdtemp()
    json.dump({k: cam[k] for k in ["position", "target", "up", "fov_y_deg", "near", "far", "width", "height"]},
              open(f"{work}/cam.json", "w"))
    page, cli = [], []
    for i in range(N + 1):  # the first of each is a warm-up
        r = d.execute_async_script("window.ssdf.timedRender().then(arguments[0])")
        t = time.perf_counter()
        subprocess.run([f"{BIN}/ssdf-client", "--server", tcp, "render", "--camera", f"{work}/cam.json", "--kernel", "grid",
                        "--radius", "1", "--no-clearance", "--out", f"{work}/out"], check=True, capture_output=True)
        c = (time.perf_counter() - t) * 1000
        if i:
            page.append(r["ms"]); cli.append(c)
finally:
    d.quit(); p.terminate(); p.wait()
med = lambda v: statistics.median(v)
print(f"| client (400x400, grid, D=1, N={N}) | median ms | min ms |")
print("|---|---|---|")
print(f"| page (WebSocket, PNG decode + shading) | {med(page):.0f} | {min(page):.0f} |")
print(f"| ssdf-client render (TCP, process, files) | {med(cli):.0f} | {min(cli):.0f} |")
print(f"page / ssdf-client: {med(page) / med(cli):.3f}")
