"""A city server (tiles in EPSG:25833): CRS and `frame="wgs84"` positions through the Python
client equal the C++ client's answers (`helio query --connect ... --frame wgs84`)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import T, cpp_many, cpp_query, flat
from helio_client import Client, InvalidParamsError, Pose, UnavailableError

CRS = [[391500.0, 5817500.0, 60.0], [391210.5, 5817395.25, 12.0], [391800.0, 5817650.0, 35.0],
       [390500.0, 5817500.0, 40.0], [391999.9, 5818100.0, 20.0], [391400.0, 5817300.0, 3.0]]
# latitude, longitude (degrees), ellipsoidal height (m), around the tile
WGS84 = [[52.496829, 13.401725, 60.0], [52.4955, 13.3985, 15.0], [52.4975, 13.4052, 40.0],
         [52.4941, 13.3950, 5.0], [52.5001, 13.4110, 80.0]]


@pytest.fixture(scope="module")
def cpp(city_server):
    return cpp_many(city_server.tcp, {
        "info": ("info", [], {}),
        "sunlit": ("sunlit", flat(CRS), {"time": T}),
        "occupancy": ("occupancy", flat(CRS), {}),
        "sunlit84": ("sunlit", flat(WGS84), {"time": T, "frame": "wgs84"}),
        "occupancy84": ("occupancy", flat(WGS84), {"frame": "wgs84"}),
        "solar84": ("solar_power", WGS84[0] + [90.0], {"time": T, "frame": "wgs84"}),
    })


def test_city_info(city_server, cpp):
    with Client(city_server.tcp) as c:
        info = c.info()
    assert info.raw == cpp["info"]
    assert info.bundle.kind == "city" and info.bundle.tiles == 3
    assert info.bundle.tile_size_m == 1000.0 and info.bundle.crs == "EPSG:25833"


def test_crs_and_wgs84_positions_equal_cpp(city_server, cpp):
    with Client(city_server.unix) as c:
        assert c.sunlit(CRS, T) == cpp["sunlit"]["sunlit"]
        assert c.occupancy(CRS) == cpp["occupancy"]["occupancy"]
        assert c.sunlit(WGS84, T, frame="wgs84") == cpp["sunlit84"]["sunlit"]
        assert c.occupancy(np.array(WGS84), frame="wgs84").tolist() == \
            cpp["occupancy84"]["occupancy"]
        assert c.solar_power(Pose(tuple(WGS84[0]), heading_deg=90.0), T, frame="wgs84") == \
            cpp["solar84"]["power_w"]
        # single points take the same path
        assert [c.sunlit(p, T, frame="wgs84") for p in WGS84] == cpp["sunlit84"]["sunlit"]
    assert len(set(cpp["occupancy"]["occupancy"])) > 1
    assert True in cpp["sunlit84"]["sunlit"]


def test_raycast_is_unavailable_on_a_city(city_server):
    with Client(city_server.tcp) as c:
        with pytest.raises(UnavailableError) as e:
            c.raycast([391500, 5817500, 100], [0, 0, -1])
        assert e.value.code == -32002


# A mission across the city's tiles, in CRS points and CRS heights.
CITY_PLAN = {"name": "across tiles",
             "vehicle": {"z_min_m": 80, "z_max_m": 120, "battery_capacity_j": 3000,
                         "battery_min_j": 300},
             "planning": {"planner": "astar", "resolution_m": 8},
             "mission": {"start": {"crs": [391210.0, 5817395.0, 90.0]},
                         "goal": {"crs": [391800.0, 5817650.0, 90.0]}, "departure": T},
             "margin_m": 100}


def test_plan_on_a_city_equals_cpp_and_is_in_the_crs(city_server, tmp_path):
    (tmp_path / "request.json").write_text(json.dumps(CITY_PLAN))
    cpp = cpp_query(city_server.tcp, "plan", tmp_path / "request.json")
    with Client(city_server.tcp) as c:
        py = c.plan(CITY_PLAN)
        occupancy = c.occupancy([p.position for p in py.path])
    assert py.status == "found", py.reason
    clocks = ("planning_time_ms", "lattice_time_ms")
    assert {k: v for k, v in py.raw["summary"].items() if k not in clocks} == \
        {k: v for k, v in cpp["summary"].items() if k not in clocks}
    assert py.raw["path"] == cpp["path"]
    assert py.frame == cpp["frame"] and py.frame["crs"] == "EPSG:25833"
    # The ends are the requested CRS points (8 m lattice), every vertex is free by the
    # server's own occupancy, and the CRS path is as long as the summary says (the CRS's
    # scale factor in Berlin is 1 - 2.5e-4 or so: within 0.1 %).
    start, goal = (np.array(CITY_PLAN["mission"][k]["crs"]) for k in ("start", "goal"))
    pts = np.array([p.position for p in py.path])
    assert np.linalg.norm(pts[0] - start) < 8 * 3 ** 0.5
    assert np.linalg.norm(pts[-1] - goal) < 8 * 3 ** 0.5
    assert set(occupancy) == {"free"}
    length = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
    assert abs(length / py.summary.path_length_m - 1) < 1e-3


def test_plan_on_a_city_refuses_local_points(city_server):
    req = {**CITY_PLAN, "mission": {**CITY_PLAN["mission"], "start": [0, 0, 90]}}
    with Client(city_server.tcp) as c:
        with pytest.raises(InvalidParamsError) as e:
            c.plan(req)
    assert e.value.code == -32602 and "mission.start: local metres" in str(e.value)
