"""Fixtures: a two-box scene package (ssdf-data import of an OBJ with two
groups) served by a real ssdfd on an ephemeral loopback port. SSDF_BIN_DIR
names the folder with ssdfd, ssdf-data and ssdf-client (CTest sets it)."""
import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

BIN = os.environ.get("SSDF_BIN_DIR", os.path.join(HERE, "..", "..", "..", "build", "bin"))


def box(lo, hi, base):
    v = [(hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2]) for i in range(8)]
    idx = [0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5]
    lines = [f"v {x} {y} {z}" for x, y, z in v]
    lines += [f"f {idx[i] + base} {idx[i + 1] + base} {idx[i + 2] + base}" for i in range(0, 36, 3)]
    return lines


@pytest.fixture(scope="session")
def bin_dir():
    for tool in ("ssdfd", "ssdf-data"):
        if not os.path.exists(os.path.join(BIN, tool)):
            pytest.skip(f"{BIN}/{tool} not built")
    return BIN


@pytest.fixture(scope="session")
def scene(tmp_path_factory, bin_dir):
    d = tmp_path_factory.mktemp("scene")
    obj = d / "boxes.obj"
    lines = ["o box_a"] + box((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5), 1)
    lines += ["o box_b"] + box((0.8, -0.5, -0.5), (1.8, 0.5, 0.5), 9)
    obj.write_text("\n".join(lines) + "\n")
    out = d / "pkg"
    subprocess.run([os.path.join(bin_dir, "ssdf-data"), "import", str(obj), "--out", str(out)], check=True,
                   stdout=subprocess.DEVNULL)
    return out


class Server:
    def __init__(self, bin_dir, scene, extra=()):
        self.proc = subprocess.Popen([os.path.join(bin_dir, "ssdfd"), "--scene", str(scene), "--listen",
                                      "127.0.0.1:0", *extra], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     text=True)
        self.address = None
        for line in self.proc.stdout:
            if line.startswith("ssdfd: listening on "):
                self.address = line.strip()[len("ssdfd: listening on "):]
                break
        assert self.address, "ssdfd did not start"

    def stop(self):
        self.proc.terminate()
        assert self.proc.wait(timeout=30) == 0


@pytest.fixture(scope="session")
def server(bin_dir, scene):
    s = Server(bin_dir, scene)
    yield s
    s.stop()


@pytest.fixture(scope="session")
def token_server(bin_dir, scene, tmp_path_factory):
    tok = tmp_path_factory.mktemp("tok") / "token"
    tok.write_text("open sesame\n")
    s = Server(bin_dir, scene, ["--token-file", str(tok)])
    yield s
    s.stop()
