"""Exceptions for the Helio protocol's errors (docs/protocol.md, "Errors").

Every error reply becomes a :class:`HelioError` subclass chosen by its code, carrying the
server's ``code`` and ``message`` and the request ``id``. Failures of the connection itself
(refused, reset, closed by the server, a timeout) are :class:`HelioConnectionError`, which has
no code.
"""

from __future__ import annotations


class HelioError(Exception):
    """An error reply of the server (or a failure talking to it).

    Attributes:
        code: the protocol error code (an int), or None for a connection failure.
        message: the server's message, which names the offending field.
        id: the id of the request that failed (None when the server could not parse it).
    """

    #: the code of this class's error family; None for the base class and connection errors
    CODE: int | None = None

    def __init__(self, code: int | None, message: str, id: object = None) -> None:
        super().__init__(f"[{code}] {message}" if code is not None else message)
        self.code = code
        self.message = message
        self.id = id


class ParseError(HelioError):
    """-32700: the request was not JSON (invalid UTF-8, nested deeper than 64, NaN...)."""

    CODE = -32700


class InvalidRequestError(HelioError):
    """-32600: not a request object (bad id, method or jsonrpc member, unknown member)."""

    CODE = -32600


class MethodNotFoundError(HelioError):
    """-32601: the server has no such method."""

    CODE = -32601


class InvalidParamsError(HelioError):
    """-32602: a parameter is missing, mistyped, non-finite, out of range or unknown."""

    CODE = -32602


class InternalError(HelioError):
    """-32603: the environment failed inside the server."""

    CODE = -32603


class LimitExceededError(HelioError):
    """-32000: a request line over max_request_bytes, or too many connections. The server
    closes the connection after this reply."""

    CODE = -32000


class UnauthorizedError(HelioError):
    """-32001: token missing or wrong, or a method before hello. The server closes the
    connection after this reply."""

    CODE = -32001


class UnavailableError(HelioError):
    """-32002: valid, but no answer here (no city mesh; a shadow volume that could not be
    built or a sun below the horizon)."""

    CODE = -32002


class TimeLimitError(HelioError):
    """-32003: a slow request (plan, shadow_volume, a solar_power batch) was not answered
    within the server's per-request time limit and was cancelled."""

    CODE = -32003


class BusyError(HelioError):
    """-32004: the server's queue of slow requests is full; nothing was done, retry later."""

    CODE = -32004


class HelioConnectionError(HelioError, ConnectionError):
    """The connection failed: refused, reset, closed by the server, or a timeout."""

    def __init__(self, message: str) -> None:
        super().__init__(None, message)


class ProtocolViolation(HelioError):
    """The server's reply broke the protocol (not JSON, or an id out of order)."""

    def __init__(self, message: str) -> None:
        super().__init__(None, message)


#: error code -> exception class
ERROR_CLASSES: dict[int, type[HelioError]] = {
    cls.CODE: cls
    for cls in (
        ParseError,
        InvalidRequestError,
        MethodNotFoundError,
        InvalidParamsError,
        InternalError,
        LimitExceededError,
        UnauthorizedError,
        UnavailableError,
        TimeLimitError,
        BusyError,
    )
}

#: codes after which the server closes the connection
CLOSING_CODES = frozenset({LimitExceededError.CODE, UnauthorizedError.CODE})


def error_from_reply(error: dict, id: object = None) -> HelioError:
    """The exception for a reply's ``error`` member (unknown codes give HelioError)."""
    code = error.get("code")
    message = str(error.get("message", ""))
    cls = ERROR_CLASSES.get(code, HelioError)
    return cls(code, message, id)
