"""Every error the client can provoke is raised as its class with the server's code and
message; bad input is refused before sending; a dead server is a clean HelioConnectionError."""

from __future__ import annotations

import datetime as dt
import math
import subprocess
import threading

import pytest

from conftest import HELIO, T, Server
from helio_client import (
    BusyError,
    Client,
    HelioConnectionError,
    HelioError,
    InvalidParamsError,
    InvalidRequestError,
    LimitExceededError,
    MethodNotFoundError,
    ParseError,
    TimeLimitError,
    UnauthorizedError,
    UnavailableError,
)
from helio_client.errors import error_from_reply


def cpp_error(address: str, *args: str) -> str:
    """The C++ client's error message (stderr of a failing `helio query --connect`)."""
    p = subprocess.run([HELIO, "query", "--connect", address, *args], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode != 0
    return p.stderr.strip()


@pytest.fixture
def c(server):
    with Client(server.tcp) as client:
        yield client


def test_invalid_params(c, server):
    with pytest.raises(InvalidParamsError) as e:
        c.call("sunlit", {"point": [0, 0, 80]})
    assert e.value.code == -32602 and isinstance(e.value, HelioError)
    assert "time" in e.value.message
    with pytest.raises(InvalidParamsError) as e:
        c.call("info", {"bogus": 1})
    assert "bogus" in e.value.message
    with pytest.raises(InvalidParamsError) as e:
        c.shadow_volume(100000, T)
    assert e.value.message in cpp_error(server.tcp, "shadow_volume", "100000", "--time", T)
    with pytest.raises(InvalidParamsError) as e:
        c.sun(-1e300)  # a time outside the years 1 to 9999
    assert c.info().bundle is not None  # the connection stays open


def test_wgs84_on_a_bundle_server_is_invalid_params(c):
    with pytest.raises(InvalidParamsError) as e:
        c.occupied([52.5, 13.4, 60], frame="wgs84")
    assert "WGS84" in e.value.message
    with pytest.raises(InvalidParamsError):
        c.occupied([0, 0, 60], frame="mars")


def test_method_not_found(c):
    with pytest.raises(MethodNotFoundError) as e:
        c.call("teleport", {})
    assert e.value.code == -32601 and "teleport" in e.value.message


def test_parse_error_and_invalid_request_from_raw_lines(c):
    r = c.send_line("{not json")
    err = error_from_reply(r["error"], r["id"])
    assert isinstance(err, ParseError) and err.code == -32700 and err.id is None
    r = c.send_line('{"id": 5, "method": "info", "colour": "red"}')
    err = error_from_reply(r["error"], r["id"])
    assert isinstance(err, InvalidRequestError) and err.code == -32600 and err.id == 5
    assert c.occupied([0, 0, 80]) is False  # both keep the connection open


def test_unavailable_sun_below_horizon(c, server):
    with pytest.raises(UnavailableError) as e:
        c.shadow_volume(93, "2026-06-21T23:00:00+02:00")
    assert e.value.code == -32002
    assert e.value.message == ("shadow_volume: building 93 (BLDG_0003000e0047c020): the sun is "
                               "below the horizon at 2026-06-21T21:00:00Z")
    assert e.value.message in cpp_error(server.tcp, "shadow_volume", "93",
                                        "--time", "2026-06-21T23:00:00+02:00")


def test_wrong_token_is_unauthorized_and_closes(token_server):
    with pytest.raises(UnauthorizedError) as e:
        Client(token_server.tcp, token="not-the-token-but-long-enough")
    assert e.value.code == -32001
    c = Client(token_server.unix, hello=False)
    with pytest.raises(UnauthorizedError):
        c.hello(token="not-the-token-but-long-enough")
    assert c.closed  # the server closes after -32001, and so does the client
    with pytest.raises(HelioConnectionError):
        c.info()


def test_pipelined_requests_after_a_wrong_token_raise_unauthorized(token_server):
    """The server answers -32001 and closes without answering the rest: the client raises
    the -32001, not a bare 'connection closed'."""
    c = Client(token_server.tcp, hello=False)
    with pytest.raises(UnauthorizedError):
        c.call_many([("hello", {"token": "not-the-token-but-long-enough"})] +
                    [("sun", {"time": T})] * 50)
    assert c.closed


def test_missing_token_and_method_before_hello_are_unauthorized(token_server):
    with pytest.raises(UnauthorizedError):
        Client(token_server.tcp)  # hello without a token
    with Client(token_server.tcp, hello=False) as c:
        with pytest.raises(UnauthorizedError) as e:
            c.info()
        assert e.value.code == -32001 and c.closed


def test_line_over_max_request_bytes_is_limit_exceeded_and_closes(limits_server):
    c = Client(limits_server.tcp)
    with pytest.raises(LimitExceededError) as e:
        c.hello(client="x" * 5000)
    assert e.value.code == -32000 and c.closed


def test_slow_request_over_the_time_limit(limits_server):
    """Building 55's shadow volume takes far longer than the limits server's 2 s."""
    with Client(limits_server.tcp) as c:
        with pytest.raises(TimeLimitError) as e:
            c.shadow_volume(55, T)
        assert e.value.code == -32003 and "shadow_volume" in e.value.message
        assert c.info().limits.max_request_time_s == 2.0  # the connection goes on


def test_busy_when_the_queue_is_full(limits_server):
    """One worker, one queue place: of three slow requests on three connections at once at
    most two are in the server, so at least one is -32004; the others time out (-32003)."""
    outcomes = []

    def one():
        with Client(limits_server.tcp) as c:
            try:
                c.shadow_volume(55, T)
                outcomes.append("result")
            except HelioError as e:
                outcomes.append(type(e))

    threads = [threading.Thread(target=one) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert outcomes.count(BusyError) >= 1, outcomes
    assert set(outcomes) <= {BusyError, TimeLimitError}, outcomes


def test_bad_input_is_refused_before_sending(c):
    with pytest.raises(ValueError, match="naive"):
        c.sun(dt.datetime(2026, 6, 21, 16, 0))
    with pytest.raises(ValueError, match="offset"):
        c.sunlit([0, 0, 80], "2026-06-21T16:00:00")
    with pytest.raises(ValueError, match="ISO 8601"):
        c.sun("tomorrow")
    with pytest.raises(ValueError, match=r"points\[1\]\[2\]: not finite"):
        c.occupied([[0, 0, 1], [0, 0, math.nan]])
    with pytest.raises(ValueError, match="3 coordinates"):
        c.occupied([0, 0])
    with pytest.raises(ValueError, match="non-finite"):
        c.call("sun", {"time": math.inf})
    assert c.occupied([0, 0, 80]) is False


def test_unreachable_server_is_a_connection_error(world):
    with pytest.raises(HelioConnectionError, match="cannot connect"):
        Client("127.0.0.1:1")
    with pytest.raises(HelioConnectionError):
        Client(f"unix:{world}/nobody.sock")
    with pytest.raises(ValueError, match="HOST:PORT"):
        Client("localhost")


def test_server_killed_mid_connection(world):
    s = Server(world, "killed", world / "bundle", "--no-warm")
    try:
        c = Client(s.tcp)
        assert c.occupied([0, 0, 80]) is False
        s.kill()
        with pytest.raises(HelioConnectionError):
            c.occupied([0, 0, 80])
        assert c.closed
    finally:
        s.stop()


def test_server_killed_during_a_slow_request(world):
    s = Server(world, "killed2", world / "bundle", "--no-warm")
    try:
        with Client(s.unix) as c:
            killer = threading.Timer(0.5, s.kill)
            killer.start()
            with pytest.raises(HelioConnectionError):
                c.shadow_volume(55, T)  # seconds of work: the kill comes first
            killer.join()
    finally:
        s.stop()
