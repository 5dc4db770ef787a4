"""Pipelining: 200 requests sent without waiting come back in order with their ids and equal
the same requests one at a time (and, for a sample, the C++ client's answers)."""

from __future__ import annotations

import datetime as dt

from conftest import T, cpp_many
from helio_client import Client, InvalidParamsError, MethodNotFoundError, Sun

START = dt.datetime(2026, 6, 21, 13, 0, tzinfo=dt.timezone.utc)
TIMES = [START + dt.timedelta(seconds=37 * i) for i in range(100)]


def calls():
    out = []
    for i, t in enumerate(TIMES):
        out.append(("sun", {"time": t.isoformat()}))
        p = [-600.0 + 11.5 * i, -200.0 + 3.25 * i, 10.0 + i * 0.9]
        out.append(("sunlit", {"point": p, "time": T}) if i % 2 else ("occupancy", {"point": p}))
    return out


def test_200_pipelined_requests_equal_one_at_a_time(server):
    cs = calls()
    assert len(cs) == 200
    with Client(server.tcp) as c:
        first_id = c._next_id
        piped = c.call_many(cs)
        assert c._next_id == first_id + 200  # one id per request, each reply's id checked
        single = [c.call(m, p) for m, p in cs]
    assert piped == single
    assert [Sun.from_json(r).time_utc for r in piped[0::2]] == [
        t.strftime("%Y-%m-%dT%H:%M:%SZ") for t in TIMES]


def test_pipelined_suns_equal_cpp(server):
    picks = [0, 41, 99]
    cpp = cpp_many(server.tcp, {i: ("sun", [], {"time": TIMES[i].isoformat()}) for i in picks})
    with Client(server.unix) as c:
        suns = c.suns(TIMES)
    assert len(suns) == 100
    for i in picks:
        assert suns[i].raw == cpp[i]
    az = [s.azimuth_deg for s in suns]
    assert az == sorted(az)  # the afternoon sun moves west


def test_errors_in_a_pipeline_keep_their_places(server):
    cs = [("sun", {"time": T}), ("nope", None), ("sunlit", {"point": [0, 0, 80]}),
          ("occupied", {"point": [0, 0, 80]})]
    with Client(server.tcp) as c:
        out = c.call_many(cs, return_exceptions=True)
        assert out[0] == c.call("sun", {"time": T})
        assert isinstance(out[1], MethodNotFoundError) and out[1].code == -32601
        assert isinstance(out[2], InvalidParamsError) and "time" in out[2].message
        assert out[3] == {"occupied": False}
        # without return_exceptions the first error is raised, after all replies were read
        try:
            c.call_many(cs)
        except MethodNotFoundError:
            pass
        else:
            raise AssertionError("no exception")
        assert c.occupied([0, 0, 80]) is False  # still in step


def test_slow_then_fast_replies_come_in_order(server):
    plan = {"vehicle": {"z_min_m": 40, "z_max_m": 80}, "planning": {"planner": "astar",
            "resolution_m": 8}, "mission": {"start": [-400, -100, 40], "goal": [300, 120, 40],
            "departure": T}}
    with Client(server.tcp) as c:
        out = c.call_many([("plan", plan), ("sunlit", {"point": [0, 0, 80], "time": T}),
                           ("info", None)])
    assert out[0]["status"] == "found" and out[1] == {"sunlit": True} and "bounds" in out[2]
