"""Every method of the protocol through the Python client equals the C++ client's answer
(`helio query --connect`) for the same request on the same server, value for value (doubles
round-trip exactly, docs/protocol.md "Values"), over TCP and a Unix socket, with and
without a token."""

from __future__ import annotations

import datetime as dt
import random

import pytest

from conftest import T, cpp_many, flat
from helio_client import Client, Pose

# Inside buildings, in the air, below ground, outside the map, odd decimals.
POINTS = [[0.0, 0.0, 5.0], [0.0, 0.0, 80.0], [-400.5, -100.25, 40.0], [15.125, 25.5, 1.0],
          [2000.0, 0.0, 10.0], [100.1, -50.3, 30.7], [217.1, -133.4, 2.0], [-639.9, 255.9, 127.9],
          [0.1, 0.2, -3.0], [300.0, 120.0, 40.0]]
rng = random.Random(20260621)
POINTS += [[rng.uniform(-650, 520), rng.uniform(-260, 260), rng.uniform(-10, 130)]
           for _ in range(30)]
DIRECTION = [0.3, -0.2, -1.0]

TABLE = {
    "hello": ("hello", [], {}),
    "info": ("info", [], {}),
    "sun": ("sun", [], {"time": T}),
    "occupied_one": ("occupied", POINTS[0], {}),
    "occupied": ("occupied", flat(POINTS), {}),
    "occupancy": ("occupancy", flat(POINTS), {}),
    "clearance": ("clearance", flat(POINTS), {}),
    "sunlit_one": ("sunlit", POINTS[1], {"time": T}),
    "sunlit": ("sunlit", flat(POINTS), {"time": T}),
    "solar": ("solar_power", POINTS[1], {"time": T}),
    "solar_att": ("solar_power", POINTS[2] + [123.5, -12.25, 7.5], {"time": T}),
    "ray_hit": ("raycast", [0, 0, 100] + DIRECTION, {}),
    "ray_miss": ("raycast", [0, 0, 100, 0, 0, 1], {}),
    "ray_short": ("raycast", [0, 0, 100] + DIRECTION + [20.5], {}),
    "sv_index": ("shadow_volume", [0], {"time": T}),
    "sv_id": ("shadow_volume", ["BLDG_0003000e0047c020"], {"time": T}),
}


@pytest.fixture(scope="module")
def cpp(server):
    return cpp_many(server.tcp, TABLE)


@pytest.fixture(scope="module")
def c(server):
    with Client(server.tcp) as client:
        yield client


def test_hello_equals_cpp(c, cpp):
    assert c.server_hello.raw == cpp["hello"]
    assert c.server_hello.methods == ("hello", "info", "sun", "occupied", "occupancy",
                                      "clearance", "sunlit", "solar_power", "raycast",
                                      "shadow_volume", "plan")
    assert c.server_hello.limits.max_batch_points == cpp["hello"]["limits"]["max_batch_points"]


def test_info_equals_cpp(c, cpp, world):
    info = c.info()
    assert info.raw == cpp["info"]
    assert info.bounds.min == tuple(cpp["info"]["bounds"]["min"])
    assert info.bundle.kind == "bundle" and info.bundle.crs == "EPSG:25833"
    assert info.bundle.resolution_m == 4.0


def test_sun_equals_cpp(c, cpp):
    want = cpp["sun"]
    for t in (T, dt.datetime(2026, 6, 21, 14, 0, tzinfo=dt.timezone.utc),
              dt.datetime(2026, 6, 21, 16, 0, tzinfo=dt.timezone(dt.timedelta(hours=2))),
              "2026-06-21T14:00:00Z"):
        s = c.sun(t)
        assert s.raw == want
        assert (s.azimuth_deg, s.elevation_deg, s.direction_enu) == (
            want["azimuth_deg"], want["elevation_deg"], tuple(want["direction_enu"]))
        assert s.time_utc == "2026-06-21T14:00:00Z" and s.above_horizon


def test_occupied_occupancy_clearance_equal_cpp(c, cpp):
    assert c.occupied(POINTS[0]) is cpp["occupied_one"]["occupied"]
    assert c.occupied(POINTS) == cpp["occupied"]["occupied"]
    assert c.occupancy(POINTS) == cpp["occupancy"]["occupancy"]
    assert c.clearance(POINTS) == cpp["clearance"]["clearance_m"]
    # occupied is exactly occupancy != free (docs/protocol.md)
    assert c.occupied(POINTS) == [o != "free" for o in c.occupancy(POINTS)]
    assert {"free", "occupied", "unknown"} == set(c.occupancy(POINTS))


def test_sunlit_equals_cpp(c, cpp):
    assert c.sunlit(POINTS[1], T) is cpp["sunlit_one"]["sunlit"]
    assert c.sunlit(POINTS, T) == cpp["sunlit"]["sunlit"]
    assert True in cpp["sunlit"]["sunlit"] and False in cpp["sunlit"]["sunlit"]


def test_solar_power_equals_cpp(c, cpp):
    assert c.solar_power(POINTS[1], T) == cpp["solar"]["power_w"]
    att = Pose(tuple(POINTS[2]), heading_deg=123.5, bank_deg=-12.25, pitch_deg=7.5)
    assert c.solar_power(att, T) == cpp["solar_att"]["power_w"]
    as_dict = {"position": POINTS[2], "heading_deg": 123.5, "bank_deg": -12.25, "pitch_deg": 7.5}
    # the batch form gives the same values as the single ones
    assert c.solar_power([POINTS[1], att, as_dict], T) == [
        cpp["solar"]["power_w"], cpp["solar_att"]["power_w"], cpp["solar_att"]["power_w"]]
    assert cpp["solar"]["power_w"] > 0


def test_raycast_equals_cpp(c, cpp):
    hit = c.raycast([0, 0, 100], DIRECTION)
    assert hit.raw == cpp["ray_hit"] and hit.hit
    assert (hit.distance_m, hit.point, hit.building, hit.building_id) == (
        cpp["ray_hit"]["distance_m"], tuple(cpp["ray_hit"]["point"]),
        cpp["ray_hit"]["building"], cpp["ray_hit"]["building_id"])
    miss = c.raycast([0, 0, 100], [0, 0, 1])
    assert miss.raw == cpp["ray_miss"] and not miss.hit and miss.distance_m is None
    short = c.raycast([0, 0, 100], DIRECTION, max_distance_m=20.5)
    assert short.raw == cpp["ray_short"]


def test_shadow_volume_equals_cpp(c, cpp):
    v = c.shadow_volume(0, T)
    assert v.raw == cpp["sv_index"]
    assert v.status == "ok" and v.closed and v.valid
    assert len(v.vertices) == len(cpp["sv_index"]["vertices"])
    assert v.vertices[0] == tuple(cpp["sv_index"]["vertices"][0])
    by_id = c.shadow_volume("BLDG_0003000e0047c020", T)
    assert by_id.raw == cpp["sv_id"] and by_id.building == cpp["sv_id"]["building"]
    assert by_id.includes_building == cpp["sv_id"]["includes_building"]


TRANSPORTS = {
    "tcp": ("server", "tcp", None),
    "unix": ("server", "unix", None),
    "tcp+token": ("token_server", "tcp", "token.txt"),
    "unix+token": ("token_server", "unix", "token.txt"),
}


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_every_transport_gives_the_cpp_answers(transport, request, world, cpp):
    """The same answers over each transport, with and without a token; the C++ client is
    asked over that same transport."""
    fixture, kind, token_file = TRANSPORTS[transport]
    srv = request.getfixturevalue(fixture)
    address = getattr(srv, kind)
    token = (world / token_file).read_text().strip() if token_file else None
    here = cpp_many(address, {k: TABLE[k] for k in ("hello", "sunlit", "occupancy")},
                    token_file=world / token_file if token_file else None)
    with Client(address, token=token) as c:
        assert c.server_hello.raw == here["hello"]
        assert c.server_hello.authenticated
        assert c.sunlit(POINTS, T) == here["sunlit"]["sunlit"] == cpp["sunlit"]["sunlit"]
        assert c.occupancy(POINTS) == here["occupancy"]["occupancy"]
        assert c.sun(T).raw == cpp["sun"]
