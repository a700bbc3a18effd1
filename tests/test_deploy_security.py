"""The control process's port against a hostile neighbour (deploy/link.py): it serves only its
own decision process, and no hello, however malformed, slow or numerous, crashes or holds it."""

from __future__ import annotations

import json
import socket
import struct
import threading
import time
from typing import Any

import pytest

from peg_in_hole.deploy.control_config import LinkConfig
from peg_in_hole.deploy.link import HANDSHAKE_S, MAX_PENDING, Link
from peg_in_hole.deploy.messages import HEADER, KINDS, MAGIC, VERSION, Channel, ProtocolError

WELCOME = {"tick_s": 0.005, "ticks_per_step": 25, "features": {}}
SECRET = "9f2c" * 16


def _frame(kind: str, text: bytes) -> bytes:
    payload = struct.pack("!I", len(text)) + text
    return HEADER.pack(MAGIC, VERSION, KINDS[kind], 0, len(payload)) + payload


def _hello(token: Any) -> bytes:
    """A hello frame as a peer may write it (the token's JSON as it comes)."""
    fields = {"seq": 0, "t_sent": 0.0, "token": token, "role": "decision"}
    return _frame("hello", json.dumps(fields).encode())


def _connect(port: int) -> socket.socket:
    return socket.create_connection(("127.0.0.1", port), timeout=5.0)


def _client(port: int, token: str, out: list[str]) -> threading.Thread:
    """A decision process's handshake in a thread; what it was answered goes to ``out``."""

    def main() -> None:
        channel = Channel(_connect(port))
        channel.send("hello", {"token": token, "role": "decision"})
        out.append(channel.receive(timeout_s=10.0).kind)
        channel.close()

    thread = threading.Thread(target=main, daemon=True)
    thread.start()
    return thread


# ---------------------------------------------------------------------------- takeover
def test_a_racer_that_connects_first_is_refused_and_the_run_s_own_process_is_served() -> None:
    link = Link(LinkConfig(port=0), secret=SECRET)
    racer = _connect(link.port)
    racer.sendall(_hello(""))  # the old default: no token on a local bind
    answers: list[str] = []
    real = _client(link.port, SECRET, answers)
    assert link.accept(10.0, WELCOME)
    real.join(timeout=10)
    assert answers == ["welcome"]
    assert link.counts.refused == 1 and link.counts.bad_tokens == 1
    assert link.counts.connections == 1
    racer.close()
    link.close()


def test_a_connection_while_the_decision_process_is_served_is_refused() -> None:
    link = Link(LinkConfig(port=0), secret=SECRET)
    real = Channel(_connect(link.port))
    real.send("hello", {"token": SECRET, "role": "decision"})
    assert link.accept(10.0, WELCOME)
    assert real.receive(timeout_s=5.0).kind == "welcome"
    intruder = _connect(link.port)
    deadline = time.monotonic() + 5.0
    while link.counts.refused == 0 and time.monotonic() < deadline:
        assert link.alive() or link.channel is None  # the per-tick check
        time.sleep(0.01)
    assert link.counts.refused == 1
    assert "connected already" in link.counts.refused_reasons[0]
    intruder.settimeout(5.0)
    assert intruder.recv(1) == b""  # closed on it
    assert link.connected and link.counts.connections == 1  # the served one goes on
    intruder.close()
    real.close()
    link.close()


# ---------------------------------------------------------------------------- crash on one frame
MALFORMED = {
    "non-ASCII token": _hello("s3crét"),
    "lone surrogate": _frame("hello", b'{"seq":0,"t_sent":0,"token":"\\ud800","role":"d"}'),
    "token not a string": _hello(12345),
    "an integer of 5000 digits": _frame("hello", b'{"seq":' + b"9" * 5000 + b"}"),
    "nested too deeply": _frame("hello", b"[" * 3000),
    "not UTF-8": _frame("hello", b'{"token":"\xff\xfe"}'),
    "an action first": _frame("action", b"{}"),
    "a large hello": _frame("hello", b" " * 100_000),
    "HTTP": b"GET / HTTP/1.1\r\nHost: x\r\n\r\n",
    "bytes after the hello": _hello("x") + b"junk",
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
@pytest.mark.parametrize("host", ["127.0.0.1", "0.0.0.0"])
def test_a_malformed_hello_is_a_refused_connection_never_a_crash(case: str, host: str) -> None:
    link = Link(LinkConfig(host=host, port=0, token="s3cret"), secret=SECRET)
    hostile = _connect(link.port)
    hostile.sendall(MALFORMED[case])
    answers: list[str] = []
    time.sleep(0.05)  # the hostile frame is there first
    real = _client(link.port, "s3cret", answers)  # the shared token of a non-local bind
    assert link.accept(10.0, WELCOME)
    real.join(timeout=10)
    assert answers == ["welcome"] and link.counts.refused == 1
    assert "s3cr" not in " ".join(link.counts.refused_reasons)  # never what was sent
    hostile.close()
    link.close()


# ---------------------------------------------------------------------------- slow trickle
def test_a_trickled_hello_is_cut_at_its_deadline_and_does_not_hold_the_real_one() -> None:
    link = Link(LinkConfig(port=0), secret=SECRET)
    frame = _hello(SECRET)  # even the right secret, one byte every 0.8 s
    hostile = _connect(link.port)
    stop = threading.Event()

    def trickle() -> None:
        for byte in frame:
            if stop.wait(0.8):
                return
            try:
                hostile.send(bytes([byte]))
            except OSError:
                return

    threading.Thread(target=trickle, daemon=True).start()
    time.sleep(0.2)
    answers: list[str] = []
    start = time.monotonic()
    real = _client(link.port, SECRET, answers)
    assert link.accept(10.0, WELCOME)
    assert time.monotonic() - start < 5.0  # not behind the trickle (it alone takes 80 s)
    real.join(timeout=10)
    assert answers == ["welcome"]
    stop.set()
    hostile.close()
    link.close()
    # alone, the trickle is refused once its second is up
    link = Link(LinkConfig(port=0), secret=SECRET)
    hostile = _connect(link.port)
    stop = threading.Event()
    threading.Thread(target=trickle, daemon=True).start()
    assert not link.accept(HANDSHAKE_S + 1.0, WELCOME)
    assert link.counts.refused == 1 and "no whole hello" in link.counts.refused_reasons[0]
    stop.set()
    hostile.close()
    link.close()


def test_a_frame_trickled_byte_by_byte_is_refused_within_its_deadline() -> None:
    a, b = socket.socketpair()
    receiver = Channel(b, frame_s=0.5)
    frame = _hello("x")

    def trickle() -> None:
        for byte in frame:
            time.sleep(0.1)  # each read is quick; the frame is not
            try:
                a.send(bytes([byte]))
            except OSError:
                return

    threading.Thread(target=trickle, daemon=True).start()
    start = time.monotonic()
    with pytest.raises(ProtocolError, match=r"not whole within 0\.5 s"):
        receiver.receive(timeout_s=5.0)
    assert time.monotonic() - start < 3.0
    a.close()
    b.close()


def test_a_flood_of_silent_connections_does_not_starve_the_real_one() -> None:
    link = Link(LinkConfig(port=0), secret=SECRET)
    accepted: list[bool] = []
    serving = threading.Thread(target=lambda: accepted.append(link.accept(20.0, WELCOME)))
    serving.start()
    flood = [_connect(link.port) for _ in range(MAX_PENDING + 4)]
    time.sleep(0.05)
    answers: list[str] = []
    real = _client(link.port, SECRET, answers)
    serving.join(timeout=20)
    real.join(timeout=10)
    assert accepted == [True] and answers == ["welcome"]
    assert link.counts.refused >= 4  # the oldest handshakes made room; the rest on welcome
    for sock in flood:
        sock.close()
    link.close()
