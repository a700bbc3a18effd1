"""The wire protocol between the decision and the control process: small, versioned frames.

A frame is a 12-byte header and a payload::

    magic b"PIH1" | version u8 | kind u8 | reserved u16 | payload length u32   (network order)
    payload: JSON length u32 | JSON object (UTF-8) | binary block (the rest)

The JSON object holds the message's fields; an observation's camera frames (or masks) travel as
the binary block (``uint8``, named by ``blob_name``, shaped by ``blob_shape``). Every message carries ``seq`` (the sender's count,
from 0) and ``t_sent`` (the sender's ``time.time()``, s); an observation names the control tick
it was taken at (``tick``) and an action the tick it applies from (``apply_tick``) and the
observation it answers (``obs_seq``), so neither side can drift from the other unnoticed.

A frame with another magic or version, an unknown kind, a payload over ``max_bytes``, bad JSON or
a missing or mistyped field raises :class:`ProtocolError` naming what was wrong; the receiver
counts it and resets the connection. A peer that closes raises :class:`ConnectionClosedError`.
"""

from __future__ import annotations

import contextlib
import json
import math
import socket
import struct
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

MAGIC = b"PIH1"
VERSION = 1
HEADER = struct.Struct("!4sBBHI")
"""magic, version, kind, reserved, payload length."""
MAX_BYTES = 1 << 20
"""Largest payload accepted by default (1 MiB; an observation with two 64×64 masks is ~9 KB)."""

BLOBS = ("frames", "masks", "view")
"""What an observation's binary block may be: the cameras' frames, masks, or the frames with
their rectification onto the measured face (:func:`~peg_in_hole.deploy.cameras.pack_view`)."""
KINDS = {"hello": 1, "welcome": 2, "observation": 3, "action": 4, "bye": 5}
"""Message kinds and their codes."""
_NAMES = {code: name for name, code in KINDS.items()}
FRAME_S = 1.0
"""How long a frame has, from its first byte, to arrive whole (s): the deadline is the frame's,
not each read's."""

REQUIRED: dict[str, dict[str, type | tuple[type, ...]]] = {
    "hello": {"seq": int, "t_sent": float, "token": str, "role": str},
    "welcome": {
        "seq": int,
        "t_sent": float,
        "tick_s": float,
        "ticks_per_step": int,
        "features": dict,
    },
    "observation": {
        "seq": int,
        "t_sent": float,
        "tick": int,
        "episode": int,
        "step": int,
        "reset": bool,
        "stage": str,
        "raw": list,
        "apply_tick": int,
    },
    "action": {
        "seq": int,
        "t_sent": float,
        "obs_seq": int,
        "apply_tick": int,
        "action": list,
        "decide_s": float,
    },
    "bye": {"seq": int, "t_sent": float, "reason": str},
}
"""The fields each kind must carry, with their types (an int is accepted for a float)."""


class ProtocolError(ValueError):
    """A frame that breaks the protocol (the connection is reset; the count goes up)."""


class ConnectionClosedError(ConnectionError):
    """The peer closed the connection (or it was reset)."""


@dataclass
class Message:
    """One decoded message: its kind, its JSON fields and its binary block."""

    kind: str
    fields: dict[str, Any]
    blob: bytes = b""

    def __getitem__(self, key: str) -> Any:
        return self.fields[key]

    def array(self, name: str) -> NDArray[np.uint8] | None:
        """The binary block as the ``uint8`` array ``name`` (``frames``: (n_cam, H, W, 3) RGB;
        ``masks``: (n_cam, H, W) classes), or None when the message carries no such block."""
        shape = self.fields.get("blob_shape")
        if not shape or self.fields.get("blob_name") != name:
            return None
        return np.frombuffer(self.blob, dtype=np.uint8).reshape(shape)


def encode(kind: str, fields: dict[str, Any], blob: bytes = b"") -> bytes:
    """The frame of one message (``fields`` are checked as the receiver checks them)."""
    if kind not in KINDS:
        raise ProtocolError(f"kind must be one of {tuple(KINDS)}, got {kind!r}")
    _check(kind, fields)
    text = json.dumps(fields, separators=(",", ":"), allow_nan=False).encode()
    payload = struct.pack("!I", len(text)) + text + blob
    return HEADER.pack(MAGIC, VERSION, KINDS[kind], 0, len(payload)) + payload


def decode_header(header: bytes, max_bytes: int = MAX_BYTES) -> tuple[str, int]:
    """The kind and payload length of a frame header; :class:`ProtocolError` if it is bad."""
    if len(header) != HEADER.size:
        raise ProtocolError(f"truncated header: {len(header)} of {HEADER.size} bytes")
    magic, version, code, _, length = HEADER.unpack(header)
    if magic != MAGIC:
        raise ProtocolError(f"bad magic {magic!r} (expected {MAGIC!r})")
    if version != VERSION:
        raise ProtocolError(f"protocol version {version} (this side speaks {VERSION})")
    if code not in _NAMES:
        raise ProtocolError(f"unknown message kind {code}")
    if length > max_bytes:
        raise ProtocolError(f"oversized frame: {length} bytes (limit {max_bytes})")
    if length < 4:
        raise ProtocolError(f"payload of {length} bytes is shorter than its JSON length field")
    return _NAMES[code], int(length)


def decode_payload(kind: str, payload: bytes) -> Message:
    """The message in a payload; :class:`ProtocolError` if it is malformed."""
    (n,) = struct.unpack("!I", payload[:4])
    if 4 + n > len(payload):
        raise ProtocolError(f"JSON length {n} runs past the payload ({len(payload) - 4} bytes)")
    try:
        fields = json.loads(payload[4 : 4 + n].decode())
    except RecursionError:
        raise ProtocolError("payload is not JSON: nested too deeply") from None
    except ValueError as err:  # bad UTF-8, bad JSON, an integer of too many digits
        raise ProtocolError(f"payload is not JSON: {err}") from None
    if not isinstance(fields, dict):
        raise ProtocolError(f"payload must be a JSON object, got {type(fields).__name__}")
    _check(kind, fields)
    blob = payload[4 + n :]
    shape = fields.get("blob_shape")
    if shape is not None:
        if not (isinstance(shape, list) and all(isinstance(v, int) and v > 0 for v in shape)):
            raise ProtocolError(f"blob_shape must be a list of positive ints, got {shape!r}")
        if math.prod(shape) != len(blob):
            raise ProtocolError(f"blob_shape {shape} does not match {len(blob)} bytes")
        if fields.get("blob_name") not in BLOBS:
            raise ProtocolError(
                f"blob_name must be one of {BLOBS}, got {fields.get('blob_name')!r}"
            )
    elif blob:
        raise ProtocolError(f"{len(blob)} bytes after the JSON without a blob_shape")
    return Message(kind, fields, blob)


def _check(kind: str, fields: dict[str, Any]) -> None:
    for name, kind_type in REQUIRED[kind].items():
        if name not in fields:
            raise ProtocolError(f"{kind} message lacks field {name!r}")
        value = fields[name]
        ok = isinstance(value, kind_type) and not (kind_type is int and isinstance(value, bool))
        if kind_type is float:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not ok:
            raise ProtocolError(
                f"{kind} field {name!r} must be {getattr(kind_type, '__name__', kind_type)}, "
                f"got {type(value).__name__}"
            )
    numbers = fields.get("action" if kind == "action" else "raw")
    if kind in ("action", "observation"):
        if not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in numbers or []
        ):
            raise ProtocolError(f"{kind} values must be finite numbers")
        size = 6 if kind == "action" else 12
        if len(numbers or []) != size:
            raise ProtocolError(f"an {kind} has {size} values, got {len(numbers or [])}")


class Channel:
    """Frames over one connected TCP socket: send whole messages, receive whole messages.

    Counts what it sent and received, and the frames it rejected; a rejected frame leaves the
    stream at an unknown place, so the caller closes the channel after a :class:`ProtocolError`.
    """

    def __init__(
        self, sock: socket.socket, max_bytes: int = MAX_BYTES, frame_s: float = FRAME_S
    ) -> None:
        self.sock = sock
        self.max_bytes = max_bytes
        self.frame_s = frame_s
        """How long a started frame has to arrive whole, s."""
        self.seq = 0
        """The next ``seq`` this side sends."""
        self.sent = 0
        self.received = 0
        if sock.family in (socket.AF_INET, socket.AF_INET6):
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # no Nagle delay

    def send(self, kind: str, fields: dict[str, Any] | None = None, blob: bytes = b"") -> int:
        """Send one message (``seq`` and ``t_sent`` filled in); returns its ``seq``."""
        seq = self.seq
        out = {**(fields or {}), "seq": seq, "t_sent": time.time()}
        try:
            self.sock.sendall(encode(kind, out, blob))
        except OSError as err:
            raise ConnectionClosedError(f"send failed: {err}") from None
        self.seq += 1
        self.sent += 1
        return seq

    def _recv(self, n: int, by: float | None, started: bool) -> bytes:
        """One ``recv`` of up to ``n`` bytes, waiting until ``perf_counter`` time ``by`` (None:
        for ever); ``started``: bytes of this frame have come (a timeout is then a
        :class:`ProtocolError`, else ``TimeoutError``)."""
        left = None if by is None else by - time.perf_counter()
        if left is not None and left <= 0:
            if started:
                raise ProtocolError(f"frame not whole within {self.frame_s:g} s")
            raise TimeoutError("no frame came in time")
        self.sock.settimeout(left)
        try:
            chunk = self.sock.recv(n)
        except TimeoutError:
            if started:
                raise ProtocolError(f"frame not whole within {self.frame_s:g} s") from None
            raise
        except OSError as err:
            raise ConnectionClosedError(f"receive failed: {err}") from None
        if not chunk:
            if started:
                raise ProtocolError("EOF inside it")
            raise ConnectionClosedError("the peer closed the connection")
        return chunk

    def _exactly(self, n: int, by: float) -> bytes:
        """The rest of a started frame: ``n`` bytes by ``perf_counter`` time ``by``."""
        chunks, got = [], 0
        while got < n:
            try:
                chunk = self._recv(min(n - got, 1 << 16), by, started=True)
            except ProtocolError as err:
                raise ProtocolError(f"truncated frame: {err}") from None
            chunks.append(chunk)
            got += len(chunk)
        return b"".join(chunks)

    def receive(self, timeout_s: float | None = None) -> Message:
        """The next whole message: ``TimeoutError`` if none starts within ``timeout_s`` (None:
        wait for ever); :class:`ProtocolError` if the frame, once its first byte is here, is
        not whole within :attr:`frame_s` (a deadline for the frame, not for each read: a
        peer trickling bytes cannot hold this side)."""
        start_by = None if timeout_s is None else time.perf_counter() + timeout_s
        try:
            first = self._recv(HEADER.size, start_by, started=False)
            by = time.perf_counter() + self.frame_s
            header = first + self._exactly(HEADER.size - len(first), by)
            kind, length = decode_header(header, self.max_bytes)
            message = decode_payload(kind, self._exactly(length, by))
        finally:
            with contextlib.suppress(OSError):  # a closed socket has none
                self.sock.settimeout(self.frame_s)  # what a send may take
        self.received += 1
        return message

    def close(self) -> None:
        """Close the socket (idempotent)."""
        with contextlib.suppress(OSError):
            self.sock.close()


__all__ = [
    "BLOBS",
    "FRAME_S",
    "KINDS",
    "MAGIC",
    "MAX_BYTES",
    "VERSION",
    "Channel",
    "ConnectionClosedError",
    "Message",
    "ProtocolError",
    "decode_header",
    "decode_payload",
    "encode",
]
