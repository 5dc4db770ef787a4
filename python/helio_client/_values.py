"""Conversions of request values: times, points, poses (docs/protocol.md, "Values")."""

from __future__ import annotations

import datetime as _dt
import math
import numbers
import sys
from typing import Any

from .types import Pose

_EPOCH = _dt.datetime(1970, 1, 1, tzinfo=_dt.timezone.utc)


def format_time(t: Any, where: str = "time") -> Any:
    """A time parameter as the protocol takes it.

    Accepts a timezone-aware ``datetime``, an ISO 8601 string with an offset
    (``2026-06-21T16:00:00+02:00``, ``...Z``), or POSIX seconds (int or float, UTC). A naive
    datetime or a string without an offset is refused: the instant would be ambiguous.
    """
    if isinstance(t, _dt.datetime):
        if t.tzinfo is None or t.utcoffset() is None:
            raise ValueError(
                f"{where}: naive datetime {t.isoformat()} has no time zone; give an aware "
                "datetime (e.g. tzinfo=datetime.timezone.utc) or an ISO 8601 string with offset"
            )
        if t.microsecond % 1000 == 0:
            spec = "milliseconds" if t.microsecond else "seconds"
            return t.isoformat(timespec=spec)
        # Not whole milliseconds: the ISO form the server reads has millisecond precision, so
        # send POSIX seconds (as the C++ RemoteEnvironment does).
        d = t - _EPOCH
        return d.days * 86400 + d.seconds + d.microseconds / 1e6
    if isinstance(t, str):
        s = t.strip()
        try:
            parsed = _dt.datetime.fromisoformat(s)
        except ValueError:
            raise ValueError(
                f"{where}: {t!r} is not an ISO 8601 time (e.g. 2026-06-21T16:00:00+02:00)"
            ) from None
        if parsed.tzinfo is None:
            raise ValueError(
                f"{where}: {t!r} has no UTC offset; add one (Z, +02:00): a local time is ambiguous"
            )
        return s
    if isinstance(t, numbers.Real) and not isinstance(t, bool):
        if not math.isfinite(float(t)):
            raise ValueError(f"{where}: {t!r} is not finite")
        return t if isinstance(t, numbers.Integral) else float(t)
    raise TypeError(
        f"{where}: expected an aware datetime, an ISO 8601 string with offset or POSIX "
        f"seconds, got {type(t).__name__}"
    )


def _numpy():
    """numpy if the caller already imported it (so this module never imports it itself)."""
    return sys.modules.get("numpy")


def is_ndarray(x: Any) -> bool:
    np = _numpy()
    return np is not None and isinstance(x, np.ndarray)


def _finite(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise TypeError(f"{where}: expected a number, got {type(v).__name__}")
    f = float(v)
    if not math.isfinite(f):
        raise ValueError(f"{where}: not finite ({f})")
    return f


def point(p: Any, where: str) -> list:
    """One [x, y, z] point as a list of floats."""
    if is_ndarray(p):
        p = p.tolist()
    try:
        n = len(p)
    except TypeError:
        raise TypeError(f"{where}: expected [x, y, z], got {type(p).__name__}") from None
    if n != 3:
        raise ValueError(f"{where}: expected 3 coordinates [x, y, z], got {n}")
    return [_finite(p[i], f"{where}[{i}]") for i in range(3)]


def is_single_point(p: Any) -> bool:
    """True for one point (x, y, z), False for a sequence of points."""
    if is_ndarray(p):
        return p.ndim == 1
    if isinstance(p, (str, bytes)):
        raise TypeError("expected a point or a sequence of points, got a string")
    try:
        first = p[0]
    except (TypeError, IndexError, KeyError):
        return False
    return isinstance(first, numbers.Real)


def points(ps: Any, where: str) -> list:
    """A sequence of points (or an (N, 3) numpy array) as a list of [x, y, z] lists."""
    if is_ndarray(ps):
        if ps.ndim != 2 or ps.shape[1] != 3:
            raise ValueError(f"{where}: expected an array of shape (N, 3), got {ps.shape}")
        np = _numpy()
        if not np.isfinite(ps).all():
            i, j = np.argwhere(~np.isfinite(ps))[0]
            raise ValueError(f"{where}[{i}][{j}]: not finite ({ps[i, j]})")
        return ps.astype(float).tolist()  # Python floats: their repr round-trips exactly
    return [point(p, f"{where}[{i}]") for i, p in enumerate(ps)]


def pose(p: Any, where: str) -> dict:
    """A pose: a Pose, a dict in the protocol's shape, or a point (attitude 0)."""
    if isinstance(p, Pose):
        point(p.position, f"{where}.position")
        return p.to_json()
    if isinstance(p, dict):
        out = dict(p)
        if "position" not in out:
            raise ValueError(f"{where}: a pose needs a 'position'")
        out["position"] = point(out["position"], f"{where}.position")
        return out
    return {"position": point(p, where)}


def poses(ps: Any, where: str) -> list:
    """Poses: Pose/dict/point items, or an (N, 3) array of positions or (N, 6) of
    [x, y, z, heading_deg, bank_deg, pitch_deg]."""
    if is_ndarray(ps):
        if ps.ndim != 2 or ps.shape[1] not in (3, 6):
            raise ValueError(
                f"{where}: expected an array of shape (N, 3) or (N, 6), got {ps.shape}")
        rows = points(ps[:, :3], where)
        if ps.shape[1] == 3:
            return [{"position": r} for r in rows]
        att = ps[:, 3:].astype(float).tolist()
        return [
            {"position": r, "heading_deg": a[0], "bank_deg": a[1], "pitch_deg": a[2]}
            for r, a in zip(rows, att)
        ]
    return [pose(p, f"{where}[{i}]") for i, p in enumerate(ps)]


def is_single_pose(p: Any) -> bool:
    if isinstance(p, (Pose, dict)):
        return True
    if is_ndarray(p):
        return p.ndim == 1
    return is_single_point(p)
