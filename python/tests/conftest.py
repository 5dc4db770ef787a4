"""Fixtures: a real Berlin bundle, atlas and city, real `helio serve` processes, and the C++
client (`helio query --connect`) to compare with.

Environment (set by python/CMakeLists.txt for ctest):
    HELIO_CLI      the helio program ($<TARGET_FILE:helio>); default ../build/app/helio
    HELIO_ASSETS   the assets folder; default ../assets
"""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "python"))  # the package from the source tree

HELIO = os.environ.get("HELIO_CLI", str(ROOT / "build" / "app" / "helio"))
ASSETS = pathlib.Path(os.environ.get("HELIO_ASSETS", str(ROOT / "assets")))
GML = ASSETS / "cities" / "berlin" / "kreuzberg_3910_5817.gml"

#: the afternoon the atlas covers (15:00 .. 17:00 CEST, 30 min slots)
T = "2026-06-21T16:00:00+02:00"
TOKEN = "python-client-test-token-0123456789"


def run_helio(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    p = subprocess.run([HELIO, *map(str, args)], capture_output=True, text=True, timeout=timeout)
    if p.returncode != 0:
        raise AssertionError(f"helio {' '.join(map(str, args))} exited {p.returncode}:\n{p.stderr}")
    return p


@pytest.fixture(scope="session")
def world(tmp_path_factory):
    """The Kreuzberg tile imported at 4 m with a 5-slot atlas, and the same file as a city of
    1 km tiles with its city atlas (about 10 s in all)."""
    if not pathlib.Path(HELIO).exists():
        pytest.fail(f"HELIO_CLI: {HELIO} does not exist (build the helio target)")
    d = tmp_path_factory.mktemp("world")
    slots = ["--start", "2026-06-21T15:00:00+02:00", "--end", "2026-06-21T17:00:00+02:00",
             "--step", "30m", "--resolution", "4"]
    run_helio("import", GML, "--resolution", 4, "--out", d / "bundle")
    run_helio("atlas", d / "bundle", *slots, "--out", d / "bundle.atlas")
    run_helio("import", GML, "--tile-size", 1000, "--resolution", 4, "--out", d / "city")
    run_helio("atlas", d / "city", *slots, "--out", d / "city.atlas")
    (d / "token.txt").write_text(TOKEN + "\n")
    (d / "wrong_token.txt").write_text("not-the-token-but-long-enough\n")
    return d


_SOCKET_DIR = []


def _socket_dir() -> str:
    if not _SOCKET_DIR:
        import atexit
        import shutil
        import tempfile

        _SOCKET_DIR.append(tempfile.mkdtemp(prefix="helio-py-", dir="/tmp"))
        atexit.register(shutil.rmtree, _SOCKET_DIR[0], True)
    return _SOCKET_DIR[0]


class Server:
    """A `helio serve` process on a free loopback port and a Unix socket."""

    def __init__(self, tmp: pathlib.Path, name: str, *args: str) -> None:
        # A Unix socket path has at most 107 bytes: keep it short, whatever the basetemp.
        self.socket_path = os.path.join(_socket_dir(), f"{name}.sock")
        self.log = open(tmp / f"{name}.log", "w")
        cmd = [HELIO, "serve", *map(str, args), "--listen", "127.0.0.1:0",
               "--socket", self.socket_path]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self.log, text=True)
        self.tcp = self.unix = None
        while self.tcp is None or self.unix is None:
            line = self.proc.stdout.readline()
            if not line:
                raise AssertionError(f"helio serve exited {self.proc.wait()}: see {self.log.name}")
            if line.startswith("listening tcp "):
                self.tcp = line.split()[2]
            elif line.startswith("listening unix "):
                self.unix = "unix:" + line.split(None, 2)[2].strip()

    def wait_for_log(self, text: str, timeout: float = 180) -> None:
        """Until the server's stderr says `text` (e.g. the clearance map is ready, so no
        clearance request meets the time limit on a loaded machine)."""
        import time

        deadline = time.monotonic() + timeout
        path = self.log.name
        while text not in pathlib.Path(path).read_text():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f"helio serve never said {text!r}: see {path}")
            time.sleep(0.05)

    def kill(self) -> None:
        self.proc.kill()
        self.proc.wait()

    def stop(self) -> int:
        """SIGTERM; the exit status (0 expected: the server drains and exits cleanly)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        rc = self.proc.wait(timeout=30)
        self.proc.stdout.close()
        self.log.close()
        return rc


@pytest.fixture(scope="session")
def server(world):
    """The bundle with its atlas, no token."""
    s = Server(world, "plain", world / "bundle", "--atlas", world / "bundle.atlas")
    s.wait_for_log("clearance map ready")
    yield s
    assert s.stop() == 0


@pytest.fixture(scope="session")
def token_server(world):
    s = Server(world, "token", world / "bundle", "--atlas", world / "bundle.atlas",
               "--token-file", world / "token.txt")
    s.wait_for_log("clearance map ready")
    yield s
    assert s.stop() == 0


@pytest.fixture(scope="session")
def city_server(world):
    s = Server(world, "city", world / "city", "--atlas", world / "city.atlas")
    yield s
    assert s.stop() == 0


@pytest.fixture(scope="session")
def limits_server(world):
    """Tight limits to provoke -32000, -32003 and -32004 and to split batches: 4 KiB lines,
    100 points per batch, 2 s per slow request, one worker and one queued slow request. No
    atlas (exact shadows)."""
    s = Server(world, "limits", world / "bundle", "--max-request-bytes", 4096, "--max-batch", 100,
               "--request-time-limit", 2, "--workers", 1, "--max-queued-jobs", 1,
               "--drain-timeout", 1, "--no-warm")
    yield s
    assert s.stop() == 0


def cpp_query(address: str, method: str, *args, time: str | None = None,
              frame: str | None = None, token_file=None):
    """The C++ client's answer (`helio query --connect ADDR METHOD ARGS --json`), parsed.
    Numbers are given as repr(float), which std::stod reads back to the same double."""
    cmd = ["query", "--connect", address, "--json"]
    if time is not None:
        cmd += ["--time", time]
    if frame is not None:
        cmd += ["--frame", frame]
    if token_file is not None:
        cmd += ["--token-file", token_file]
    cmd += [method, *(repr(a) if isinstance(a, float) else str(a) for a in args)]
    return json.loads(run_helio(*cmd).stdout)


def cpp_many(address: str, table: dict, token_file=None) -> dict:
    """`cpp_query` for every entry of {key: (method, args, kwargs)}, run concurrently (each is
    a process start; the server answers them side by side)."""
    from concurrent.futures import ThreadPoolExecutor

    def one(item):
        method, args, kw = item
        return cpp_query(address, method, *args, token_file=token_file, **kw)

    with ThreadPoolExecutor(max_workers=8) as pool:
        futures = {k: pool.submit(one, v) for k, v in table.items()}
        return {k: f.result() for k, f in futures.items()}


def flat(points):
    """[[x, y, z], ...] -> [x, y, z, x, y, z, ...] (helio query's argument form)."""
    return [c for p in points for c in p]
