"""The decision/control wire protocol: frames round-trip, and every kind of bad frame is
refused with its reason (deploy/messages.py)."""

from __future__ import annotations

import json
import socket
import struct

import numpy as np
import pytest

from peg_in_hole.deploy.messages import (
    HEADER,
    MAGIC,
    VERSION,
    Channel,
    ConnectionClosedError,
    ProtocolError,
    decode_header,
    decode_payload,
    encode,
)

OBS = {
    "seq": 3,
    "t_sent": 1.5,
    "tick": 100,
    "apply_tick": 100,
    "episode": 0,
    "step": 4,
    "reset": False,
    "stage": "insertion",
    "raw": [0.1] * 12,
}
ACTION = {
    "seq": 0,
    "t_sent": 2.0,
    "obs_seq": 3,
    "apply_tick": 100,
    "action": [0.0, 0.1, -0.2, 0.0, 0.0, 1.0],
    "decide_s": 1e-4,
}


def _decode(frame: bytes) -> object:
    kind, length = decode_header(frame[: HEADER.size])
    assert length == len(frame) - HEADER.size
    return decode_payload(kind, frame[HEADER.size :])


def test_an_observation_with_frames_round_trips() -> None:
    frames = np.arange(2 * 4 * 5 * 3, dtype=np.uint8).reshape(2, 4, 5, 3)
    fields = {**OBS, "blob_name": "frames", "blob_shape": [2, 4, 5, 3]}
    message = _decode(encode("observation", fields, frames.tobytes()))
    assert message.kind == "observation" and message.fields == fields  # type: ignore[attr-defined]
    np.testing.assert_array_equal(message.array("frames"), frames)  # type: ignore[attr-defined]
    assert message.array("masks") is None  # type: ignore[attr-defined]


def _frame(kind_code: int, payload: bytes, magic: bytes = MAGIC, version: int = VERSION) -> bytes:
    return HEADER.pack(magic, version, kind_code, 0, len(payload)) + payload


def _payload(fields: dict[str, object], blob: bytes = b"") -> bytes:
    text = json.dumps(fields).encode()
    return struct.pack("!I", len(text)) + text + blob


BAD = {
    "bad magic": (_frame(4, _payload(ACTION), magic=b"HTTP"), "bad magic"),
    "other version": (_frame(4, _payload(ACTION), version=9), "version 9"),
    "unknown kind": (_frame(77, _payload(ACTION)), "unknown message kind"),
    "not json": (_frame(4, struct.pack("!I", 5) + b"{oops"), "not JSON"),
    "json runs past": (_frame(4, struct.pack("!I", 999) + b"{}"), "runs past"),
    "missing field": (
        _frame(4, _payload({k: v for k, v in ACTION.items() if k != "obs_seq"})),
        "lacks field 'obs_seq'",
    ),
    "wrong type": (_frame(4, _payload({**ACTION, "apply_tick": "soon"})), "apply_tick"),
    "five values": (_frame(4, _payload({**ACTION, "action": [0.0] * 5})), "6 values"),
    "not finite": (
        _frame(4, _payload(ACTION).replace(b"1.0]", b"NaN]")),
        "finite",
    ),
    "blob size": (
        _frame(3, _payload({**OBS, "blob_name": "frames", "blob_shape": [2, 2]}, b"abc")),
        "does not match",
    ),
    "blob without shape": (_frame(3, _payload(OBS, b"xyz")), "without a blob_shape"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_frame_is_refused_with_its_reason(case: str) -> None:
    frame, reason = BAD[case]
    with pytest.raises(ProtocolError, match=reason):
        _decode(frame)


def test_an_oversized_frame_is_refused_from_its_header() -> None:
    header = HEADER.pack(MAGIC, VERSION, 4, 0, 10_000)
    with pytest.raises(ProtocolError, match="oversized"):
        decode_header(header, max_bytes=1000)


def test_a_channel_sends_whole_messages_and_names_truncation_and_close() -> None:
    a, b = socket.socketpair()
    left, right = Channel(a), Channel(b)
    seq = left.send("action", {k: v for k, v in ACTION.items() if k not in ("seq", "t_sent")})
    got = right.receive(timeout_s=1.0)
    assert got.kind == "action" and got["seq"] == seq == 0 and left.seq == 1
    frame = encode("action", ACTION)
    a.sendall(frame[: len(frame) - 3])  # the frame's end never comes
    a.close()
    with pytest.raises(ProtocolError, match="truncated"):
        right.receive(timeout_s=1.0)
    with pytest.raises(ConnectionClosedError):
        right.receive(timeout_s=1.0)
    right.close()
