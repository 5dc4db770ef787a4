"""`plan` through the Python client equals `helio plan` on the same scenario (its
summary.json) and the C++ client's `helio query --connect ADDR plan request.json`."""

from __future__ import annotations

import datetime as dt
import json

import pytest

from conftest import T, cpp_query, run_helio
from helio_client import Client, InvalidParamsError, PathPoint, PlanResult

# The protocol's example (docs/protocol.md, plan), and the energy objective's own planner
# over a longer hop.
REQUESTS = {
    "astar": {"name": "kreuzberg hop",
              "vehicle": {"z_min_m": 40, "z_max_m": 80, "battery_capacity_j": 3000,
                          "battery_min_j": 300},
              "planning": {"planner": "astar", "resolution_m": 8},
              "mission": {"start": [-400, -100, 40], "goal": [300, 120, 40], "departure": T}},
    "energy": {"name": "energy hop",
               "vehicle": {"z_min_m": 30, "z_max_m": 70, "battery_capacity_j": 3000,
                           "battery_min_j": 300},
               "planning": {"resolution_m": 8, "objective": "energy"},
               "mission": {"start": [-300, -150, 32], "goal": [200, 100, 40],
                           "departure": "2026-06-21T17:00:00+02:00"}},
}
# wall-clock times differ run to run
CLOCKS = ("planning_time_ms", "lattice_time_ms")


def without_clocks(result: dict) -> dict:
    out = json.loads(json.dumps(result))
    for k in CLOCKS:
        out["summary"].pop(k)
    return out


@pytest.fixture(scope="module", params=sorted(REQUESTS))
def planned(request, world, server, tmp_path_factory):
    """The same mission through `helio plan` (a scenario with the world), the C++ client
    and the Python client."""
    req = REQUESTS[request.param]
    d = tmp_path_factory.mktemp("plan_" + request.param)
    scenario = {**req, "city": {"bundle": str(world / "bundle"),
                                "atlas": str(world / "bundle.atlas")}}
    (d / "scenario.json").write_text(json.dumps(scenario))
    (d / "request.json").write_text(json.dumps(req))
    run_helio("plan", d / "scenario.json", "--out", d / "out")
    cli = json.loads((d / "out" / "summary.json").read_text())
    cpp = cpp_query(server.tcp, "plan", d / "request.json")
    with Client(server.tcp) as c:
        py = c.plan(req)
    return cli, cpp, py


def test_plan_equals_helio_plan_and_the_cpp_client(planned):
    cli, cpp, py = planned
    assert isinstance(py, PlanResult)
    assert py.status == "found" and py.summary.feasible
    assert without_clocks(py.raw) == without_clocks(cli) == without_clocks(cpp)


def test_plan_result_is_typed(planned):
    cli, _, py = planned
    assert all(isinstance(p, PathPoint) for p in py.path)
    assert [p.position for p in py.path] == [tuple(p["position"]) for p in cli["path"]]
    assert [p.battery_j for p in py.path] == [p["battery_j"] for p in cli["path"]]
    assert [p.time_s for p in py.path] == [p["time_s"] for p in cli["path"]]
    assert py.summary.battery_min_j == min(p.battery_j for p in py.path)
    assert py.summary.nodes_expanded == cli["summary"]["nodes_expanded"]
    assert py.departure == cli["departure"]


def test_departure_as_datetime(server):
    req = dict(REQUESTS["astar"])
    req["mission"] = {**req["mission"], "departure": dt.datetime(
        2026, 6, 21, 16, 0, tzinfo=dt.timezone(dt.timedelta(hours=2)))}
    with Client(server.tcp) as c:
        a, b = c.plan(req), c.plan(REQUESTS["astar"])
    assert without_clocks(a.raw) == without_clocks(b.raw)


def test_plan_outcomes_and_errors(server):
    with Client(server.tcp) as c:
        blocked = c.plan({**REQUESTS["astar"], "mission": {
            **REQUESTS["astar"]["mission"], "start": [5000, 0, 40]}})
        assert blocked.status == "start_occupied" and blocked.path == []
        with pytest.raises(InvalidParamsError) as e:
            c.plan({**REQUESTS["astar"], "vehicle": {"speed_mps": -1}})
        assert "vehicle.speed_mps" in e.value.message
        with pytest.raises(InvalidParamsError) as e:
            c.plan({**REQUESTS["astar"], "city": "/etc"})  # the world is the server's
        assert e.value.code == -32602
