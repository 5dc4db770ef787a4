"""Typed results of the Helio protocol (docs/protocol.md, "Methods").

Units are SI: metres, seconds, joules, watts; angles in degrees (``*_deg``) with the exact
radian values alongside where the server gives them (``*_rad``). Positions are ``(x, y, z)``
tuples in the server's frame (a bundle's local east-north-up metres, a city's CRS). A value
the server reports as ``null`` (a non-finite number) is ``None``.

Every dataclass keeps the reply's JSON object in ``raw`` (not compared, not shown in repr).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

Vec3 = tuple  # (x, y, z), floats or None for a non-finite component


def _vec3(v: Any) -> Optional[Vec3]:
    return None if v is None else tuple(v)


@dataclass(frozen=True)
class Limits:
    """The server's limits (``--max-request-bytes``, ``--max-batch``, ...)."""

    max_request_bytes: int
    max_batch_points: int
    max_connections: int
    idle_timeout_s: float
    #: None when the server has no per-request time limit
    max_request_time_s: Optional[float]
    max_queued_jobs: int
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_json(cls, j: dict) -> "Limits":
        return cls(
            j["max_request_bytes"],
            j["max_batch_points"],
            j["max_connections"],
            j["idle_timeout_s"],
            j.get("max_request_time_s"),
            j["max_queued_jobs"],
            raw=j,
        )


@dataclass(frozen=True)
class Hello:
    """The answer to ``hello``: protocol version, server, method names, limits."""

    protocol: int
    server: str
    version: str
    methods: tuple
    authenticated: bool
    limits: Limits
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_json(cls, j: dict) -> "Hello":
        return cls(
            j["protocol"],
            j["server"],
            j["version"],
            tuple(j["methods"]),
            j["authenticated"],
            Limits.from_json(j["limits"]),
            raw=j,
        )


@dataclass(frozen=True)
class Bounds:
    """An axis-aligned box, metres in the server's frame."""

    min: Vec3
    max: Vec3

    @classmethod
    def from_json(cls, j: dict) -> "Bounds":
        return cls(_vec3(j["min"]), _vec3(j["max"]))


@dataclass(frozen=True)
class BundleInfo:
    """What the server serves: a bundle (``kind == "bundle"``) or a city of tiles."""

    bundle_id: str
    crs: str
    #: the georeference of the local frame: latitude, longitude (degrees), height (m)
    origin_lat_deg: float
    origin_lon_deg: float
    origin_h_m: float
    resolution_m: float
    #: the atlas's path, or None
    atlas: Optional[str]
    kind: str
    #: a city's tile count and tile edge (metres); None for a bundle
    tiles: Optional[int] = None
    tile_size_m: Optional[float] = None
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_json(cls, j: dict) -> "BundleInfo":
        o = j["origin"]
        return cls(
            j["bundle_id"],
            j["crs"],
            o["lat_deg"],
            o["lon_deg"],
            o["h_m"],
            j["resolution_m"],
            j.get("atlas"),
            j.get("kind", "bundle"),
            j.get("tiles"),
            j.get("tile_size_m"),
            raw=j,
        )


@dataclass(frozen=True)
class Info:
    """The answer to ``info``: the served volume, the bundle and the limits."""

    protocol: int
    server: str
    bounds: Bounds
    #: None for a server over a bare environment
    bundle: Optional[BundleInfo]
    limits: Limits
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_json(cls, j: dict) -> "Info":
        b = j.get("bundle")
        return cls(
            j["protocol"],
            j["server"],
            Bounds.from_json(j["bounds"]),
            None if b is None else BundleInfo.from_json(b),
            Limits.from_json(j["limits"]),
            raw=j,
        )


@dataclass(frozen=True)
class Sun:
    """The sun seen from the bundle origin (a city: the reference tile's origin)."""

    time_utc: str
    #: from true north, eastward
    azimuth_deg: float
    #: geometric zenith angle
    zenith_deg: float
    #: refracted zenith angle
    apparent_zenith_deg: float
    #: 90 - zenith_deg
    elevation_deg: float
    azimuth_rad: float
    zenith_rad: float
    apparent_zenith_rad: float
    #: unit vector towards the apparent sun, east-north-up
    direction_enu: Vec3
    above_horizon: bool
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_json(cls, j: dict) -> "Sun":
        return cls(
            j["time_utc"],
            j["azimuth_deg"],
            j["zenith_deg"],
            j["apparent_zenith_deg"],
            j["elevation_deg"],
            j["azimuth_rad"],
            j["zenith_rad"],
            j["apparent_zenith_rad"],
            _vec3(j["direction_enu"]),
            j["above_horizon"],
            raw=j,
        )


@dataclass(frozen=True)
class Pose:
    """A vehicle pose for ``solar_power``: position (m) and attitude in degrees.

    heading from true north eastward, bank right wing down positive, pitch nose up positive.
    """

    position: Vec3
    heading_deg: float = 0.0
    bank_deg: float = 0.0
    pitch_deg: float = 0.0

    def to_json(self) -> dict:
        return {
            "position": [float(c) for c in self.position],
            "heading_deg": float(self.heading_deg),
            "bank_deg": float(self.bank_deg),
            "pitch_deg": float(self.pitch_deg),
        }


@dataclass(frozen=True)
class RaycastHit:
    """The first triangle of the city mesh a ray meets; ``hit`` False when it meets none
    (then the other fields are None)."""

    hit: bool
    distance_m: Optional[float] = None
    point: Optional[Vec3] = None
    #: the building's index (as shadow_volume takes it) and its source id
    building: Optional[int] = None
    building_id: Optional[str] = None
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_json(cls, j: dict) -> "RaycastHit":
        if not j["hit"]:
            return cls(False, raw=j)
        return cls(
            True, j["distance_m"], _vec3(j["point"]), j["building"], j.get("building_id"), raw=j
        )


@dataclass(frozen=True)
class ShadowVolume:
    """The exact shadow volume of one building (docs/shadow_volumes.md): a closed,
    outward-oriented triangle mesh in local metres with its attributes."""

    building: int
    building_id: str
    time_utc: str
    status: str
    valid: bool
    closed: bool
    self_intersecting: bool
    bounds_volume: bool
    building_repaired: bool
    includes_building: bool
    volume_m3: Optional[float]
    sun_azimuth_deg: Optional[float]
    sun_elevation_deg: Optional[float]
    sun_direction_enu: Vec3
    ground_z_m: Optional[float]
    sweep_length_m: Optional[float]
    #: [(x, y, z), ...] metres
    vertices: list
    #: [(i, j, k), ...] indices into vertices
    triangles: list
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_json(cls, j: dict) -> "ShadowVolume":
        return cls(
            j["building"],
            j["building_id"],
            j["time_utc"],
            j["status"],
            j["valid"],
            j["closed"],
            j["self_intersecting"],
            j["bounds_volume"],
            j["building_repaired"],
            j.get("includes_building", False),
            j["volume_m3"],
            j["sun_azimuth_deg"],
            j["sun_elevation_deg"],
            _vec3(j["sun_direction_enu"]),
            j["ground_z_m"],
            j["sweep_length_m"],
            [tuple(v) for v in j["vertices"]],
            [tuple(t) for t in j["triangles"]],
            raw=j,
        )


@dataclass(frozen=True)
class PathPoint:
    """One vertex of a planned path: where, when (s after departure), the battery's charge
    (J) on arrival, whether it is in the sun and the panel's power there (W)."""

    position: Vec3
    time_s: float
    battery_j: float
    sunlit: bool
    solar_power_w: float

    @classmethod
    def from_json(cls, j: dict) -> "PathPoint":
        return cls(_vec3(j["position"]), j["time_s"], j["battery_j"], j["sunlit"],
                   j["solar_power_w"])


@dataclass(frozen=True)
class PlanSummary:
    """A plan's metrics, as in ``helio plan``'s summary.json."""

    flight_time_s: Optional[float]
    path_length_m: Optional[float]
    energy_used_j: Optional[float]
    solar_gained_j: Optional[float]
    net_energy_j: Optional[float]
    battery_min_j: Optional[float]
    battery_final_j: Optional[float]
    feasible: bool
    time_in_shadow_s: Optional[float]
    privacy_cost: Optional[float]
    nodes_expanded: int
    #: wall-clock times of the search and of building the lattice (differ run to run)
    planning_time_ms: Optional[float]
    lattice_time_ms: Optional[float]

    @classmethod
    def from_json(cls, j: dict) -> "PlanSummary":
        names = cls.__dataclass_fields__
        return cls(**{k: j.get(k) for k in names})


@dataclass(frozen=True)
class PlanResult:
    """The answer to ``plan``: the status (``found``, ``no_path``, ``infeasible_energy``,
    ``start_occupied``, ``goal_occupied``, ``time_out``), the path and its summary."""

    status: str
    reason: str
    planner: str
    objective: str
    scenario: str
    #: ISO 8601 UTC
    departure: str
    path: list  # of PathPoint
    summary: PlanSummary
    #: On a city: {"crs": ..., "tile": ...}, the tile whose frame the search ran in (the path
    #: is in the city's CRS). None on a bundle.
    frame: Optional[dict] = None
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def found(self) -> bool:
        return self.status == "found"

    @classmethod
    def from_json(cls, j: dict) -> "PlanResult":
        return cls(
            j["status"],
            j["reason"],
            j["planner"],
            j["objective"],
            j["scenario"],
            j["departure"],
            [PathPoint.from_json(p) for p in j["path"]],
            PlanSummary.from_json(j["summary"]),
            frame=j.get("frame"),
            raw=j,
        )
