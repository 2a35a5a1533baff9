#!/usr/bin/env python3
"""Render latency seen by the browser page (request -> shaded image on
screen: the canvas updated and the next frame drawn, over the WebSocket) vs
ssdf-client render (process start -> files written, over TCP) for the same
request: the scene's default camera, grid kernel, D = 1, the same outputs (the
colour, distance, nearest id and the per-pixel truth), 400x400, one request at
a time, alternating (docs/architecture.md §11). Prints a table, then where the
time goes: the server's own time for each client's requests (queue + render,
from ssdfd's log) and the page's phases.

Measured (2 cores shared with llvmpipe, headless Chromium and other builds,
load 4-10; N = 12, four runs alternated with the code before;
docs/architecture.md §11): page / ssdf-client 1.009, 1.003, 0.965, 1.047x
median; the page's time beyond its server time 109, 125, 70, 159 ms against
ssdf-client's 67, 106, 68, 116 ms. Before (Beast's auto-fragment cut each
4.6 MB answer into 4 KiB WebSocket frames, 70-180 ms in transit; the shading
took 30-90 ms in JavaScript and waited for the PNG decode): 1.122, 1.064,
1.213, 1.076x, 218-285 ms beyond the server time; 1.106-1.155x on a quieter
machine.

Usage: web_latency.py BIN_DIR SCENE [N]   (needs chromium, chromedriver, python3-selenium)"""
import json, statistics, subprocess, sys, tempfile, time
from selenium import webdriver
from selenium.webdriver.chrome.service import Service

BIN, SCENE = sys.argv[1], sys.argv[2]
N = int(sys.argv[3]) if len(sys.argv) > 3 else 10
work = tempfile.mkdtemp()
log = open(f"{work}/ssdfd.log", "w+")
p = subprocess.Popen([f"{BIN}/ssdfd", "--scene", SCENE, "--listen", "127.0.0.1:0", "--http", "127.0.0.1:0"],
                     stdout=subprocess.PIPE, stderr=log, text=True)
tcp = url = None
while not (tcp and url):
    line = p.stdout.readline()
    if not line: sys.exit("ssdfd ended before it listened: " + open(f"{work}/ssdfd.log").read()[-2000:])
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
    json.dump({k: cam[k] for k in ["position", "target", "up", "fov_y_deg", "near", "far", "width", "height"]},
              open(f"{work}/cam.json", "w"))
    page, cli = [], []
    for i in range(N + 1):  # the first of each is a warm-up
        r = d.execute_async_script("window.ssdf.timedRender().then(arguments[0])")
        t = time.perf_counter()
        # --threshold (the page's 50 mm) makes ssdf-client ask for the same outputs as the page: distance,
        # nearest id, colour, and the per-pixel truth (visible id, depth, witness) its report needs.
        subprocess.run([f"{BIN}/ssdf-client", "--server", tcp, "render", "--camera", f"{work}/cam.json", "--kernel", "grid",
                        "--radius", "1", "--threshold", "50", "--out", f"{work}/out"], check=True, capture_output=True)
        c = (time.perf_counter() - t) * 1000
        if i:
            page.append(r); cli.append(c)
finally:
    d.quit(); p.terminate(); p.wait()

# The server's time (queue + render, PNG encode included) of each render, by transport.
log.seek(0)
ws_sessions, server = set(), {"websocket": [], "stream": []}
for line in log:
    f = dict(kv.split("=", 1) for kv in line.split() if "=" in kv)
    if f.get("event") == "session_open" and f.get("transport") == "websocket": ws_sessions.add(f["session"])
    if f.get("event") == "render":
        server["websocket" if f["session"] in ws_sessions else "stream"].append(float(f["queue_ms"]) + float(f["render_ms"]))
srv_page, srv_cli = server["websocket"][-N:], server["stream"][-N:]

med = statistics.median
ms = [r["ms"] for r in page]
print(f"| client (400x400, grid, D=1, N={N}) | median ms | min ms | median server ms | median client-side ms |")
print("|---|---|---|---|---|")
print(f"| page (WebSocket, shaded image on screen) | {med(ms):.0f} | {min(ms):.0f} | {med(srv_page):.0f} | "
      f"{med([a - b for a, b in zip(ms, srv_page)]):.0f} |")
print(f"| ssdf-client render (TCP, process, files) | {med(cli):.0f} | {min(cli):.0f} | {med(srv_cli):.0f} | "
      f"{med([a - b for a, b in zip(cli, srv_cli)]):.0f} |")
print(f"page / ssdf-client: {med(ms) / med(cli):.3f}")
print("page phases, median ms after the request (server time = queue + render):")
print(f"  server {med([r['server_ms'] + r['queue_ms'] for r in page]):.0f}  " +
      "  ".join(f"{k} {med([r['phases'][k] for r in page]):.0f}"
                for k in ["received", "decoded", "factors", "png", "shaded", "show_end"]) +
      f"  shown {med([r['shown_ms'] for r in page]):.0f}  on screen {med(ms):.0f}")
