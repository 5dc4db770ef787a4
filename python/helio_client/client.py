"""The connection to a ``helio serve`` (docs/protocol.md): framing, hello, pipelining.

One JSON object per line each way. Requests go out as fast as the socket takes them while the
replies are read as they come (one ``selectors`` loop), so pipelining any number of requests
never deadlocks against the server's back-pressure (it stops reading a connection whose replies
are not read).
"""

from __future__ import annotations

import json
import selectors
import socket
from typing import Any, Iterable, Optional, Sequence

from . import _values as V
from .errors import (
    CLOSING_CODES,
    HelioConnectionError,
    HelioError,
    ProtocolViolation,
    error_from_reply,
)
from .types import Hello, Info, PlanResult, RaycastHit, ShadowVolume, Sun

_READ_CHUNK = 1 << 20
_WRITE_CHUNK = 1 << 16


def parse_address(address: Any) -> tuple:
    """``"HOST:PORT"``, ``"unix:PATH"`` (as ``helio query --connect``) or ``(host, port)``
    -> (family, sockaddr)."""
    if isinstance(address, tuple) and len(address) == 2:
        return socket.AF_INET, (str(address[0]), int(address[1]))
    if not isinstance(address, str):
        raise TypeError(
            f"address: expected 'HOST:PORT', 'unix:PATH' or (host, port), got {address!r}")
    if address.startswith("unix:"):
        path = address[len("unix:"):]
        if not path:
            raise ValueError("address: 'unix:' needs a socket path")
        return socket.AF_UNIX, path
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ValueError(f"address: {address!r} is not HOST:PORT or unix:PATH")
    return socket.AF_INET, (host.strip("[]"), int(port))


class Client:
    """A connection to a Helio server.

    >>> with Client("127.0.0.1:7531", token=None) as c:   # doctest: +SKIP
    ...     c.sunlit([0, 0, 80], "2026-06-21T16:00:00+02:00")

    Args:
        address: ``"HOST:PORT"``, ``"unix:PATH"`` or ``(host, port)``.
        token: the server's token (``helio serve --token-file``); sent in ``hello``.
        timeout: seconds to wait for the server before HelioConnectionError.
        hello: send ``hello`` on connecting (needed first when the server has a token); its
            answer is :attr:`server_hello`.
        client_name: the ``client`` field of ``hello``.
        split_batches: split a batch over the server's ``max_batch_points`` or
            ``max_request_bytes`` into several requests (pipelined), as the C++ client does.

    Raises:
        HelioConnectionError: the server cannot be reached.
        UnauthorizedError: the token is wrong or missing (the server closes the connection).
    """

    def __init__(
        self,
        address: Any,
        *,
        token: Optional[str] = None,
        timeout: float = 60.0,
        hello: bool = True,
        client_name: str = "helio_client (python)",
        split_batches: bool = True,
    ) -> None:
        family, sockaddr = parse_address(address)
        self.address = address
        self.timeout = timeout
        self.split_batches = split_batches
        self.server_hello: Optional[Hello] = None
        self._next_id = 1
        self._rbuf = b""
        self._closed = False
        self._sock = socket.socket(family, socket.SOCK_STREAM)
        try:
            self._sock.settimeout(timeout)
            self._sock.connect(sockaddr)
        except OSError as e:
            self._sock.close()
            self._closed = True
            raise HelioConnectionError(f"cannot connect to {address}: {e}") from e
        if family == socket.AF_INET:
            self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        if hello:
            try:
                self.hello(token=token, client=client_name)
            except BaseException:
                self.close()
                raise

    # ---- lifetime -------------------------------------------------------------------------

    def close(self) -> None:
        """Close the connection (idempotent)."""
        if not self._closed:
            self._closed = True
            self._sock.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ---- raw requests ---------------------------------------------------------------------

    def _request_line(self, method: str, params: Optional[dict]) -> tuple:
        rid = self._next_id
        self._next_id += 1
        req: dict = {"id": rid, "method": method}
        if params is not None:
            req["params"] = params
        try:
            text = json.dumps(req, allow_nan=False, separators=(",", ":"))
        except ValueError as e:  # NaN or infinity: JSON has neither
            raise ValueError(f"{method}: params hold a non-finite number ({e})") from None
        return rid, text.encode() + b"\n"

    def _exchange(self, lines: Sequence[bytes], ids: Sequence[Any]) -> list:
        """Send the lines and read one reply per line, in order; the replies as dicts."""
        if self._closed:
            raise HelioConnectionError("the connection is closed")
        out = memoryview(b"".join(lines))
        sent = 0
        replies: list = []
        sel = selectors.DefaultSelector()
        self._sock.setblocking(False)
        try:
            sel.register(self._sock, selectors.EVENT_READ | selectors.EVENT_WRITE)
            while len(replies) < len(lines):
                self._take_lines(replies, ids)
                if len(replies) == len(lines):
                    break
                events = sel.select(self.timeout)
                if not events:
                    raise HelioConnectionError(
                        f"no reply from {self.address} within {self.timeout} s"
                    )
                for _, mask in events:
                    if mask & selectors.EVENT_WRITE and sent < len(out):
                        try:
                            sent += self._sock.send(out[sent:sent + _WRITE_CHUNK])
                        except (BrokenPipeError, ConnectionResetError):
                            sent = len(out)  # the server closed: read what it said first
                        if sent == len(out):
                            sel.modify(self._sock, selectors.EVENT_READ)
                    if mask & selectors.EVENT_READ:
                        data = self._sock.recv(_READ_CHUNK)
                        if not data:
                            self._take_lines(replies, ids)
                            if len(replies) < len(lines):
                                _raise_closing_error(replies)
                                raise HelioConnectionError(
                                    f"the server closed the connection after {len(replies)} "
                                    f"of {len(lines)} replies"
                                )
                        self._rbuf += data
        except (BlockingIOError, InterruptedError):  # pragma: no cover - select said ready
            raise HelioConnectionError("socket not ready") from None
        except HelioError:
            self.close()
            raise
        except OSError as e:
            self.close()
            raise HelioConnectionError(f"connection to {self.address} failed: {e}") from e
        finally:
            sel.close()
            if not self._closed:
                self._sock.setblocking(True)
                self._sock.settimeout(self.timeout)
        if any("error" in r and r["error"].get("code") in CLOSING_CODES for r in replies):
            self.close()  # the server closes after these; so do we
        return replies

    def _take_lines(self, replies: list, ids: Sequence[Any]) -> None:
        while len(replies) < len(ids):
            nl = self._rbuf.find(b"\n")
            if nl < 0:
                return
            line, self._rbuf = self._rbuf[:nl], self._rbuf[nl + 1:]
            if not line.strip():
                continue
            try:
                reply = json.loads(line)
            except ValueError as e:
                raise ProtocolViolation(f"reply is not JSON: {e}: {line[:200]!r}") from None
            want = ids[len(replies)]
            got = reply.get("id") if isinstance(reply, dict) else None
            # An error to a request the server could not parse carries id null.
            if got != want and not (got is None and "error" in reply):
                raise ProtocolViolation(f"reply id {got!r} where {want!r} was expected")
            replies.append(reply)

    @staticmethod
    def _outcome(reply: dict) -> Any:
        if "error" in reply:
            return error_from_reply(reply["error"], reply.get("id"))
        return reply.get("result")

    def call(self, method: str, params: Optional[dict] = None) -> Any:
        """One request; its ``result`` (a dict), or the error raised as a HelioError subclass."""
        rid, line = self._request_line(method, params)
        out = self._outcome(self._exchange([line], [rid])[0])
        if isinstance(out, HelioError):
            raise out
        return out

    def call_many(
        self, calls: Iterable[tuple], *, return_exceptions: bool = False
    ) -> list:
        """Pipelining: send every ``(method, params)`` without waiting, then the results in
        the same order (replies come in request order; their ids are checked).

        With ``return_exceptions`` an error is returned in its place as a HelioError;
        otherwise the first error is raised once every reply has been read (so the
        connection stays usable unless the error closes it).
        """
        pairs = [self._request_line(m, p) for m, p in calls]
        replies = self._exchange([l for _, l in pairs], [i for i, _ in pairs])
        outs = [self._outcome(r) for r in replies]
        if not return_exceptions:
            for o in outs:
                if isinstance(o, HelioError):
                    raise o
        return outs

    def send_line(self, line: str | bytes) -> Any:
        """Send one raw request line (no newline needed) and return its reply as a dict,
        errors included (not raised). For testing a server's handling of bad input."""
        data = line.encode() if isinstance(line, str) else line
        if not data.endswith(b"\n"):
            data += b"\n"
        return self._exchange([data], [_AnyId()])[0]

    # ---- batches --------------------------------------------------------------------------

    def _limits(self) -> tuple:
        if self.server_hello is None or not self.split_batches:
            return None, None
        lim = self.server_hello.limits
        return lim.max_batch_points, lim.max_request_bytes

    def _batch(self, method: str, key: str, items: list, params: dict, member: str) -> list:
        """A batch request split to the server's limits; the concatenated answers."""
        max_n, max_bytes = self._limits()
        chunks = [items]
        if max_n and len(items) > max_n:
            chunks = [items[i:i + max_n] for i in range(0, len(items), max_n)]
        pairs: list = []
        while chunks:
            chunk = chunks.pop(0)
            rid, line = self._request_line(method, {**params, key: chunk})
            if max_bytes and len(line) > max_bytes and len(chunk) > 1:
                half = len(chunk) // 2
                chunks[:0] = [chunk[:half], chunk[half:]]
                continue
            pairs.append((rid, line))
        replies = self._exchange([l for _, l in pairs], [i for i, _ in pairs])
        values: list = []
        for r in replies:
            out = self._outcome(r)
            if isinstance(out, HelioError):
                raise out
            values += out[member]
        return values

    @staticmethod
    def _with_frame(params: dict, frame: Optional[str]) -> dict:
        if frame is not None:
            params["frame"] = frame
        return params

    def _per_point(self, method, member, p, params, frame, as_numpy, dtype):
        params = self._with_frame(params, frame)
        if V.is_single_point(p):
            return self.call(method, {**params, "point": V.point(p, "point")})[member]
        values = self._batch(method, "points", V.points(p, "points"), params, member)
        return _as_array(values, dtype, V.is_ndarray(p) if as_numpy is None else as_numpy)

    # ---- the protocol's methods -----------------------------------------------------------

    def hello(self, token: Optional[str] = None, client: Optional[str] = None,
              protocol: Optional[int] = 1) -> Hello:
        """``hello``: authenticate (token) and learn the server's methods and limits."""
        params: dict = {}
        if token is not None:
            params["token"] = token
        if protocol is not None:
            params["protocol"] = protocol
        if client is not None:
            params["client"] = client
        self.server_hello = Hello.from_json(self.call("hello", params))
        return self.server_hello

    def info(self) -> Info:
        """``info``: bounds (m), the bundle or city served, the limits."""
        return Info.from_json(self.call("info"))

    def sun(self, time: Any) -> Sun:
        """``sun``: the sun's position at ``time`` seen from the bundle origin."""
        return Sun.from_json(self.call("sun", {"time": V.format_time(time)}))

    def suns(self, times: Iterable[Any]) -> list:
        """One ``sun`` per time, pipelined (the protocol has no batch form of ``sun``)."""
        calls = [("sun", {"time": V.format_time(t, f"times[{i}]")}) for i, t in enumerate(times)]
        return [Sun.from_json(r) for r in self.call_many(calls)]

    def occupied(self, points: Any, *, frame: Optional[str] = None,
                 as_numpy: Optional[bool] = None) -> Any:
        """``occupied``: True where the map does not say free (building, ground, unknown).

        ``points`` is one point ``[x, y, z]`` (answer: a bool) or many (a list of points or an
        ``(N, 3)`` numpy array; answer: a list, or a numpy bool array when given an array or
        ``as_numpy=True``). ``frame="wgs84"``: positions are [lat_deg, lon_deg, h_m] (a city
        server only).
        """
        return self._per_point("occupied", "occupied", points, {}, frame, as_numpy, "bool")

    def occupancy(self, points: Any, *, frame: Optional[str] = None,
                  as_numpy: Optional[bool] = None) -> Any:
        """``occupancy``: ``"free"``, ``"occupied"`` or ``"unknown"`` per point (as occupied)."""
        return self._per_point("occupancy", "occupancy", points, {}, frame, as_numpy, "str")

    def clearance(self, points: Any, *, frame: Optional[str] = None,
                  as_numpy: Optional[bool] = None) -> Any:
        """``clearance``: metres to the nearest occupied cell, capped at the server's
        ``--clearance-max`` (as occupied; None/NaN for a non-finite value)."""
        return self._per_point("clearance", "clearance_m", points, {}, frame, as_numpy, "float")

    def sunlit(self, points: Any, time: Any, *, frame: Optional[str] = None,
               as_numpy: Optional[bool] = None) -> Any:
        """``sunlit``: True where the sun at ``time`` reaches the point (as occupied)."""
        params = {"time": V.format_time(time)}
        return self._per_point("sunlit", "sunlit", points, params, frame, as_numpy, "bool")

    def solar_power(self, poses: Any, time: Any, *, frame: Optional[str] = None,
                    as_numpy: Optional[bool] = None) -> Any:
        """``solar_power``: the panel's electrical power (W, 0 in shadow) at ``time``.

        ``poses``: one pose (a :class:`Pose`, a dict ``{"position": ..., "heading_deg": ...}``
        or a bare point, attitude 0) -> a float; or many (a list of those, or a numpy array
        ``(N, 3)`` of positions or ``(N, 6)`` of x, y, z, heading, bank, pitch in degrees) ->
        a list or numpy array.
        """
        params = self._with_frame({"time": V.format_time(time)}, frame)
        if V.is_single_pose(poses):
            return self.call("solar_power", {**params, "pose": V.pose(poses, "pose")})["power_w"]
        values = self._batch("solar_power", "poses", V.poses(poses, "poses"), params, "power_w")
        return _as_array(values, "float", V.is_ndarray(poses) if as_numpy is None else as_numpy)

    def raycast(self, origin: Any, direction: Any, max_distance_m: Optional[float] = None, *,
                frame: Optional[str] = None) -> RaycastHit:
        """``raycast``: the first triangle of the city mesh on the ray from ``origin`` along
        ``direction`` (any non-zero length), up to ``max_distance_m`` metres."""
        params = {"origin": V.point(origin, "origin"), "direction": V.point(direction, "direction")}
        if max_distance_m is not None:
            params["max_distance_m"] = float(max_distance_m)
        return RaycastHit.from_json(self.call("raycast", self._with_frame(params, frame)))

    def shadow_volume(self, building: int | str, time: Any, *,
                      max_length_m: Optional[float] = None,
                      ground_z_m: Optional[float] = None) -> ShadowVolume:
        """``shadow_volume``: the exact shadow volume of a building (its index as raycast
        reports it, or its source id) for the sun at ``time``. A slow request (seconds for a
        complex building; TimeLimitError past the server's limit)."""
        params: dict = {"time": V.format_time(time)}
        if isinstance(building, str):
            params["building_id"] = building
        else:
            params["building"] = int(building)
        if max_length_m is not None:
            params["max_length_m"] = float(max_length_m)
        if ground_z_m is not None:
            params["ground_z_m"] = float(ground_z_m)
        return ShadowVolume.from_json(self.call("shadow_volume", params))

    def plan(self, scenario: dict) -> PlanResult:
        """``plan``: plan a mission over the served world.

        ``scenario`` is a mission scenario (docs/scenarios.md) without its world: ``name``,
        ``vehicle``, ``planning``, ``mission``, ``privacy``. ``mission.departure`` may be an
        aware datetime. Every planner outcome is a result (``status``); errors are for a
        malformed scenario (InvalidParamsError naming the field) or the time limit. On a
        city, start and goal are ``{"crs": [e, n, h]}`` or ``{"lat", "lon", "h"}``, the band is
        in the same heights, ``margin_m`` (default 200) grows the search box, and the path
        comes back in the city's CRS with ``frame`` set (docs/protocol.md, "plan on a city").
        """
        params = dict(scenario)
        mission = params.get("mission")
        if isinstance(mission, dict) and "departure" in mission:
            params["mission"] = {**mission, "departure": V.format_time(
                mission["departure"], "mission.departure")}
        return PlanResult.from_json(self.call("plan", params))


def _raise_closing_error(replies: list) -> None:
    """An error after which the server closed (-32000, -32001) explains a closed connection
    better than the closing itself: raise it."""
    for r in replies:
        if "error" in r and r["error"].get("code") in CLOSING_CODES:
            raise error_from_reply(r["error"], r.get("id"))


class _AnyId:
    """Matches any reply id (send_line does not know the id of the line it sends)."""

    def __eq__(self, other: object) -> bool:
        return True

    def __ne__(self, other: object) -> bool:
        return False


def _as_array(values: list, dtype: str, numpy: bool) -> Any:
    if not numpy:
        return values
    import numpy as np  # only when asked for

    if dtype == "float":
        return np.array([np.nan if v is None else v for v in values], dtype=float)
    if dtype == "bool":
        return np.array(values, dtype=bool)
    return np.array(values, dtype=str)


def connect(address: Any, **kwargs: Any) -> Client:
    """``Client(address, **kwargs)``: connect and say hello."""
    return Client(address, **kwargs)
