"""Batches of 1000 points as lists and as numpy arrays equal the C++ client's batch answers;
batches over the server's limits are split; numpy is imported only when used."""

from __future__ import annotations

import random
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, T, cpp_many, flat
from helio_client import Client, InvalidParamsError, LimitExceededError, Pose

rng = random.Random(1000)
POINTS = [[rng.uniform(-650, 520), rng.uniform(-260, 260), rng.uniform(-10, 130)]
          for _ in range(1000)]


@pytest.fixture(scope="module")
def cpp(server):
    return cpp_many(server.tcp, {
        "sunlit": ("sunlit", flat(POINTS), {"time": T}),
        "occupancy": ("occupancy", flat(POINTS), {}),
        "clearance": ("clearance", flat(POINTS), {}),
    })


def test_list_batch_of_1000_equals_cpp(server, cpp):
    with Client(server.unix) as c:
        assert c.sunlit(POINTS, T) == cpp["sunlit"]["sunlit"]
        assert c.occupancy(POINTS) == cpp["occupancy"]["occupancy"]
        assert c.clearance(POINTS) == cpp["clearance"]["clearance_m"]
        assert c.occupied(POINTS) == [o != "free" for o in cpp["occupancy"]["occupancy"]]
    assert len(set(cpp["sunlit"]["sunlit"])) == 2 and len(set(cpp["occupancy"]["occupancy"])) == 3


def test_numpy_batch_of_1000_equals_cpp(server, cpp):
    pts = np.array(POINTS)
    with Client(server.tcp) as c:
        sunlit = c.sunlit(pts, T)
        assert isinstance(sunlit, np.ndarray) and sunlit.dtype == bool and sunlit.shape == (1000,)
        assert sunlit.tolist() == cpp["sunlit"]["sunlit"]
        clearance = c.clearance(pts)
        assert clearance.dtype == float
        assert clearance.tolist() == cpp["clearance"]["clearance_m"]  # bit-exact
        assert c.occupancy(pts).tolist() == cpp["occupancy"]["occupancy"]
        assert c.occupied(pts).tolist() == [o != "free" for o in cpp["occupancy"]["occupancy"]]
        # a list in, numpy out on request; numpy in, list out on request
        assert isinstance(c.sunlit(POINTS, T, as_numpy=True), np.ndarray)
        assert c.sunlit(pts, T, as_numpy=False) == cpp["sunlit"]["sunlit"]
        # float32 input is widened exactly
        f32 = pts.astype(np.float32)
        assert c.occupancy(f32).tolist() == c.occupancy(f32.astype(float).tolist())


def test_solar_power_batch_equals_single_poses(server):
    """Batch poses (list of Pose, numpy (N, 3) and (N, 6)) equal the single-pose answers,
    which test_methods checks against the C++ client."""
    att = np.array([[x, y, z, 10.0 * i, 5.0 - i, 2.5] for i, (x, y, z) in enumerate(POINTS[:40])])
    with Client(server.tcp) as c:
        singles = [c.solar_power(Pose(tuple(r[:3]), r[3], r[4], r[5]), T) for r in att.tolist()]
        assert c.solar_power(att, T).tolist() == singles
        assert c.solar_power([Pose(tuple(r[:3]), r[3], r[4], r[5]) for r in att.tolist()], T) \
            == singles
        flat_poses = [c.solar_power(p, T) for p in POINTS[:40]]
        assert c.solar_power(att[:, :3], T).tolist() == flat_poses
    assert any(w > 0 for w in singles) and any(w == 0 for w in singles)


def test_batches_over_the_limits_are_split(limits_server, server):
    """The limits server takes 100 points per batch and 4 KiB per line: the client splits a
    1000-point batch into requests under both and the answers equal the unsplit ones."""
    with Client(server.tcp) as ref:
        want = ref.occupancy(POINTS)
    with Client(limits_server.tcp) as c:
        assert c.server_hello.limits.max_batch_points == 100
        assert c.server_hello.limits.max_request_bytes == 4096
        assert c.occupancy(POINTS) == want
        assert c.occupancy(np.array(POINTS)).tolist() == want
    with Client(limits_server.tcp, split_batches=False) as c:
        with pytest.raises(InvalidParamsError) as e:
            c.occupancy([[0, 0, 0]] * 101)  # 101 points, under 4 KiB: over the batch limit
        assert e.value.code == -32602 and "100" in e.value.message
        with pytest.raises(LimitExceededError) as e:
            c.occupancy(POINTS)  # one line over 4 KiB: -32000 and the server closes
        assert e.value.code == -32000
        assert c.closed


def test_numpy_is_not_imported_unless_used(server):
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); from helio_client import Client\n"
        "with Client(sys.argv[2]) as c:\n"
        "    r = c.sunlit([[0, 0, 80], [1, 2, 3]], '2026-06-21T16:00:00+02:00')\n"
        "    c.clearance([[0, 0, 80]]); c.solar_power([[0, 0, 80]], 1782050400)\n"
        "assert isinstance(r, list), r\n"
        "print('numpy' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(ROOT / "python"), server.tcp],
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
