"""The client's own behaviour: addresses, time conversion, and a peer that breaks the
protocol (a real socket whose other end is this test: `helio serve` never sends a wrong id
or stays silent, so these cases need a peer that does)."""

from __future__ import annotations

import datetime as dt
import socket
import threading

import pytest

from conftest import T
from helio_client import Client, HelioConnectionError, ProtocolViolation, format_time


def test_tuple_address_and_connection_error_type(server):
    host, port = server.tcp.rsplit(":", 1)
    with Client((host, int(port))) as c:
        assert c.sunlit([0, 0, 80], T) is True
    with pytest.raises(ConnectionError) as e:  # HelioConnectionError is a ConnectionError
        Client("127.0.0.1:1")
    assert isinstance(e.value, HelioConnectionError) and e.value.code is None


def test_time_forms(server):
    utc = dt.timezone.utc
    assert format_time("2026-06-21T16:00:00+02:00") == "2026-06-21T16:00:00+02:00"
    assert format_time(dt.datetime(2026, 6, 21, 14, 0, 0, 250000, tzinfo=utc)) == \
        "2026-06-21T14:00:00.250+00:00"
    fine = dt.datetime(2026, 6, 21, 14, 0, 0, 123456, tzinfo=utc)
    posix = format_time(fine)
    assert isinstance(posix, float) and posix == fine.timestamp()
    with Client(server.tcp) as c:
        assert c.sun(fine).raw == c.sun(posix).raw
        assert c.sun(fine).time_utc == "2026-06-21T14:00:00.123Z"
        assert c.sun(dt.datetime(2026, 6, 21, 14, 0, 0, 250000, tzinfo=utc)).raw == \
            c.sun("2026-06-21T14:00:00.250Z").raw


class Peer:
    """A listening socket that answers each request line with `reply(request_line)`."""

    def __init__(self, reply):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(1)
        self.address = "127.0.0.1:%d" % self.sock.getsockname()[1]
        self.reply = reply
        self.thread = threading.Thread(target=self.serve, daemon=True)
        self.thread.start()

    def serve(self):
        conn, _ = self.sock.accept()
        with conn:
            buf = b""
            while True:
                data = conn.recv(65536)
                if not data:
                    return
                buf += data
                while b"\n" in buf:
                    line, buf = buf.split(b"\n", 1)
                    out = self.reply(line)
                    if out is None:
                        continue
                    conn.sendall(out)

    def close(self):
        self.sock.close()


def test_a_reply_with_the_wrong_id_is_a_protocol_violation():
    peer = Peer(lambda line: b'{"jsonrpc":"2.0","id":999,"result":{}}\n')
    try:
        c = Client(peer.address, hello=False)
        with pytest.raises(ProtocolViolation, match="reply id 999"):
            c.call("info")
        assert c.closed
    finally:
        peer.close()


def test_a_reply_that_is_not_json_is_a_protocol_violation():
    peer = Peer(lambda line: b"hello there\n")
    try:
        with pytest.raises(ProtocolViolation, match="not JSON"):
            Client(peer.address, hello=False).call("info")
    finally:
        peer.close()


def test_no_reply_within_the_timeout_is_a_connection_error():
    peer = Peer(lambda line: None)  # reads, never answers
    try:
        c = Client(peer.address, hello=False, timeout=0.5)
        with pytest.raises(HelioConnectionError, match="no reply"):
            c.call("info")
        assert c.closed
    finally:
        peer.close()
