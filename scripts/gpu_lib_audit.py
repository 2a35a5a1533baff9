#!/usr/bin/env python3
# gpu_lib_audit.py BUNDLE LDDEBUG_DIR — the library audit of scripts/gpu-check.sh --audit-libs:
# every shared object a bundled program needs comes from the bundle or is the host's
# (docs/gpu-check.md). Prints "PASS ..." or "FAIL ..." in one line.
# LD_DEBUG=files: "file=NAME [0];  needed by WHO [0]" / "dynamically loaded
# by WHO" when an object is first mapped, "calling init: PATH" when it runs.
# The bundle side: objects under the bundle; the host side: glibc, the GL
# loaders and the driver (by name), and whatever a host-side object loads.
import os, re, sys, fnmatch
bundle, logs = os.path.realpath(sys.argv[1]), sys.argv[2]
host = ["ld-linux*", "linux-vdso*", "libc.so*", "libm.so*", "libmvec.so*", "libpthread.so*", "libdl.so*",
        "librt.so*", "libresolv.so*", "libutil.so*", "libanl.so*", "libnsl.so*", "libnss_*", "libthread_db.so*",
        "libGL.so*", "libGLX*", "libEGL*", "libGLES*", "libGLdispatch.so*", "libOpenGL.so*", "libnvidia*",
        "libcuda*"]
def is_host(n):
    return any(fnmatch.fnmatch(os.path.basename(n), h) for h in host)
bundled = set(os.listdir(os.path.join(bundle, "lib")))
load = re.compile(r"file=(\S+) \[\d+\];\s+(needed by|dynamically loaded by) (\S+)")
mapped = re.compile(r"file=(\S+) \[\d+\];\s+generating link map")
init = re.compile(r"calling init: (\S+)")
bad, used_host, objects, procs = set(), set(), 0, 0
for f in sorted(os.listdir(logs)):
    procs += 1
    side = {}  # name or path -> "bundle" | "host"
    asked = {}  # name -> who asked for it, until it is mapped (a failed
                # dlopen, such as TBB probing for libirml, is never mapped)
    def side_of(who):
        w = os.path.realpath(who) if who.startswith("/") else who
        if w.startswith(bundle + "/"):
            return "bundle"
        return side.get(who) or side.get(os.path.basename(who)) or ("host" if is_host(who) else "bundle")
    for line in open(os.path.join(logs, f), errors="replace"):
        m = load.search(line)
        if m:
            asked[m.group(1)] = m.group(3)
            continue
        m = mapped.search(line)
        if m and m.group(1) in asked:
            name, who = m.group(1), asked.pop(m.group(1))
            objects += 1
            s = "host" if is_host(name) or side_of(who) == "host" else "bundle"
            side[name] = side[os.path.basename(name)] = s
            if s == "bundle" and os.path.basename(name) not in bundled:
                bad.add(f"{name} (needed by {os.path.basename(who)})")
            continue
        m = init.search(line)
        if m:
            p, n = os.path.realpath(m.group(1)), os.path.basename(m.group(1))
            if p.startswith(bundle + "/"):
                continue
            if side.get(n) == "host" or side.get(m.group(1)) == "host" or is_host(n):
                used_host.add(n)
            elif n in bundled or side.get(n) == "bundle":
                bad.add(f"{m.group(1)} (loaded from outside the bundle)")
print(("FAIL " if bad else "PASS ") + f"{objects} loads in {procs} processes; from the host: "
      + (", ".join(sorted(used_host)) or "nothing") + ("; NOT FROM THE BUNDLE: " + ", ".join(sorted(bad)) if bad else ""))
