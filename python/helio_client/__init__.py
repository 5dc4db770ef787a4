"""A client for the Helio environment protocol (docs/protocol.md, docs/python.md).

Standard library only; numpy is used for batch answers when the caller passes numpy arrays
(or asks with ``as_numpy=True``), never imported otherwise.

    from helio_client import Client
    with Client("127.0.0.1:7531") as c:
        c.sunlit([0, 0, 80], "2026-06-21T16:00:00+02:00")
"""

from .client import Client, connect, parse_address
from .errors import (
    BusyError,
    HelioConnectionError,
    HelioError,
    InternalError,
    InvalidParamsError,
    InvalidRequestError,
    LimitExceededError,
    MethodNotFoundError,
    ParseError,
    ProtocolViolation,
    TimeLimitError,
    UnauthorizedError,
    UnavailableError,
)
from .types import (
    Bounds,
    BundleInfo,
    Hello,
    Info,
    Limits,
    PathPoint,
    PlanResult,
    PlanSummary,
    Pose,
    RaycastHit,
    ShadowVolume,
    Sun,
)
from ._values import format_time

__version__ = "0.1.0"

__all__ = [
    "Client", "connect", "parse_address", "format_time",
    "HelioError", "HelioConnectionError", "ProtocolViolation", "ParseError",
    "InvalidRequestError", "MethodNotFoundError", "InvalidParamsError", "InternalError",
    "LimitExceededError", "UnauthorizedError", "UnavailableError", "TimeLimitError", "BusyError",
    "Bounds", "BundleInfo", "Hello", "Info", "Limits", "PathPoint", "PlanResult", "PlanSummary",
    "Pose", "RaycastHit", "ShadowVolume", "Sun",
]
