"""The control process's end of the decision link: a TCP listener, the handshake, a per-tick
liveness check, and the action path with injectable latency, jitter and drops (the ``sim``
backend's test of what a real network and a busy decision process do).

Only a decision process that knows a secret is served: the ``secret`` the run hands its own
decision process out of band, or the shared ``token`` (a non-local bind needs one, for a
decision process elsewhere). The listener binds ``127.0.0.1`` by default. Handshakes are served
side by side, at most :data:`MAX_PENDING` at once, each with :data:`HANDSHAKE_S` for its whole
hello; a connection that sends anything else, too slowly, or the wrong secret is refused and
counted, and so is one that comes while a decision process is connected. A frame that breaks
the protocol after the handshake is counted and the connection reset; the decision process may
then connect again. Its settings are :class:`~peg_in_hole.deploy.control_config.LinkConfig`.
"""

from __future__ import annotations

import contextlib
import errno
import hmac
import select
import socket
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from peg_in_hole.deploy.control_config import HELLO_BYTES, LinkConfig
from peg_in_hole.deploy.messages import (
    HEADER,
    Channel,
    ConnectionClosedError,
    Message,
    ProtocolError,
    decode_header,
    decode_payload,
    encode,
)

HANDSHAKE_S = 1.0
"""How long a connection has, from its accept, for its whole hello, s."""
MAX_PENDING = 8
"""Handshakes served at once (and the listen backlog): a ninth connection refuses the oldest."""


@dataclass
class LinkCounts:
    """What the link saw over a run."""

    protocol_errors: list[str] = field(default_factory=list)
    connections: int = 0
    losses: int = 0
    dropped: int = 0
    bad_tokens: int = 0
    refused: int = 0
    """Connections refused: a wrong secret, a bad or slow hello, too many at once, or one
    while a decision process is connected."""
    refused_reasons: list[str] = field(default_factory=list)
    """Why, the first :data:`KEPT_REASONS` of them (never what the peer sent)."""


KEPT_REASONS = 20
"""Reasons kept of the protocol errors and of the refused connections."""


class _Pending:
    """An accepted connection whose hello is not whole yet: read without blocking, by its
    deadline."""

    def __init__(self, sock: socket.socket) -> None:
        sock.setblocking(False)
        self.sock = sock
        self.deadline = time.perf_counter() + HANDSHAKE_S
        self._buffer = b""

    def read(self) -> Message | None:
        """What has come: the hello once it is whole, else None; :class:`ProtocolError` or
        :class:`ConnectionClosedError` for a connection to refuse."""
        try:
            chunk = self.sock.recv(HEADER.size + HELLO_BYTES + 1)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError as err:
            raise ConnectionClosedError(f"receive failed: {err.strerror}") from None
        if not chunk:
            raise ConnectionClosedError("closed before its hello was whole")
        self._buffer += chunk
        if len(self._buffer) < HEADER.size:
            return None
        kind, length = decode_header(self._buffer[: HEADER.size], HELLO_BYTES)
        if kind != "hello":
            raise ProtocolError(f"expected hello, got {kind}")
        if len(self._buffer) < HEADER.size + length:
            return None
        if len(self._buffer) > HEADER.size + length:
            raise ProtocolError("bytes after the hello before the welcome")
        return decode_payload(kind, self._buffer[HEADER.size :])

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.close()


class Link:
    """The listener and the one decision connection it serves at a time: a hello must carry
    ``secret`` (the run's own decision process) or the shared ``config.token``; with neither,
    an empty token (a local bind in a test)."""

    def __init__(self, config: LinkConfig, secret: str = "") -> None:
        config.validate()
        self.config = config
        self.counts = LinkCounts()
        self._secrets = tuple(_utf8(t) for t in (secret, config.token) if t) or (b"",)
        self._pending: list[_Pending] = []
        self._rng = np.random.default_rng(config.seed)
        self._queue: list[tuple[float, Message]] = []  # (usable at, action), injected delay
        self.channel: Channel | None = None
        family = socket.AF_INET6 if ":" in config.host else socket.AF_INET
        self.server = socket.socket(family, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.server.bind((config.host, config.port))
        except OSError as err:
            self.server.close()
            if err.errno == errno.EADDRINUSE:
                raise ValueError(
                    f"port {config.port} on {config.host} is in use (another control process?); "
                    "choose another with --port"
                ) from None
            raise ValueError(f"cannot bind {config.host}:{config.port}: {err.strerror}") from None
        self.server.listen(MAX_PENDING)
        self.port = int(self.server.getsockname()[1])
        """The port bound (the chosen one when ``port`` was 0)."""

    @property
    def connected(self) -> bool:
        return self.channel is not None

    def refuse(self, reason: str) -> None:
        """Count a refused connection and why."""
        self.counts.refused += 1
        if len(self.counts.refused_reasons) < KEPT_REASONS:
            self.counts.refused_reasons.append(reason)

    def accept(self, timeout_s: float, welcome: dict[str, Any]) -> bool:
        """Serve handshakes for up to ``timeout_s``; True once a decision process with a right
        secret is welcomed. The others are refused and counted; handshakes still going on at
        the end go on at the next call."""
        end = time.perf_counter() + timeout_s
        while True:
            now = time.perf_counter()
            for pending in [p for p in self._pending if p.deadline <= now]:
                self._drop_pending(pending, f"no whole hello within {HANDSHAKE_S:g} s")
            if now >= end:
                return False
            wake = min([end] + [p.deadline for p in self._pending])
            socks = [self.server] + [p.sock for p in self._pending]
            ready, _, _ = select.select(socks, [], [], max(0.0, wake - now))
            for pending in [p for p in self._pending if p.sock in ready]:
                if self._handshake(pending, welcome):
                    return True
            if self.server in ready:
                self._take()

    def _take(self) -> None:
        """Accept a waiting connection into the handshakes (the oldest refused when full)."""
        try:
            sock, _ = self.server.accept()
        except OSError:
            return  # gone before it was taken
        if len(self._pending) >= MAX_PENDING:
            self._drop_pending(self._pending[0], f"more than {MAX_PENDING} handshakes at once")
        self._pending.append(_Pending(sock))

    def _drop_pending(self, pending: _Pending, reason: str) -> None:
        self._pending.remove(pending)
        pending.close()
        self.refuse(reason)

    def _handshake(self, pending: _Pending, welcome: dict[str, Any]) -> bool:
        """Read what ``pending`` sent; True once it is welcomed."""
        try:
            hello = pending.read()
        except (ProtocolError, ConnectionClosedError) as err:
            self._drop_pending(pending, f"handshake: {err}")
            return False
        if hello is None:
            return False
        if not any(hmac.compare_digest(_utf8(hello["token"]), s) for s in self._secrets):
            self.counts.bad_tokens += 1
            with contextlib.suppress(OSError, ProtocolError):
                pending.sock.send(_bye("bad token"))
            self._drop_pending(pending, "handshake: bad token")
            return False
        self._pending.remove(pending)
        pending.sock.setblocking(True)
        channel = Channel(pending.sock, self.config.max_bytes)
        try:
            channel.send("welcome", dict(welcome))
        except ConnectionClosedError:
            channel.close()
            self.refuse("handshake: closed before the welcome")
            return False
        for other in list(self._pending):
            self._drop_pending(other, "another decision process was welcomed")
        self.channel = channel
        self.counts.connections += 1
        self._queue.clear()
        return True

    def drop_connection(self, reason: str | None = None) -> None:
        """Close the decision connection (a protocol error names ``reason``)."""
        if reason is not None:
            self.counts.protocol_errors.append(reason)
        if self.channel is not None:
            self.channel.close()
            self.channel = None
            self.counts.losses += 1
        self._queue.clear()

    def alive(self) -> bool:
        """Whether the connection is up: a cheap check once a tick (a readable socket with
        nothing to read is a closed peer; data waiting is left for :meth:`poll`)."""
        channel = self.channel
        if channel is None:
            return False
        ready, _, _ = select.select([channel.sock, self.server], [], [], 0)
        if not ready:
            return True
        if channel.sock in ready:
            try:
                data = channel.sock.recv(1, socket.MSG_PEEK | socket.MSG_DONTWAIT)
            except BlockingIOError:
                data = b"?"
            except OSError:
                data = b""
            if not data:
                self.drop_connection()
                return False
        if self.server in ready:  # one served already: refuse it now, the backlog stays free
            with contextlib.suppress(OSError):
                sock, _ = self.server.accept()
                sock.close()
                self.refuse("a decision process is connected already")
        return True

    def send(self, kind: str, fields: dict[str, object], blob: bytes = b"") -> int:
        """Send on the connection; a failure drops it and raises ``ConnectionClosedError``."""
        if self.channel is None:
            raise ConnectionClosedError("no decision process is connected")
        try:
            return self.channel.send(kind, fields, blob)
        except ConnectionClosedError:
            self.drop_connection()
            raise

    def poll(self, until_s: float) -> Message | None:
        """The next action usable before ``perf_counter`` time ``until_s`` (after its injected
        delay), or None at ``until_s``; reads what arrives meanwhile. A protocol error or a
        closed peer drops the connection and returns None."""
        while True:
            now = time.perf_counter()
            if self._queue and self._queue[0][0] <= now:
                return self._queue.pop(0)[1]
            wake = min(until_s, self._queue[0][0]) if self._queue else until_s
            if now >= until_s or self.channel is None:
                return None
            if wake > now:
                ready, _, _ = select.select([self.channel.sock], [], [], wake - now)
                if not ready:
                    continue
            try:
                message = self.channel.receive(timeout_s=0.5)
            except ProtocolError as err:
                self.drop_connection(str(err))
                return None
            except (ConnectionClosedError, TimeoutError):
                self.drop_connection()
                return None
            if message.kind != "action":
                self.drop_connection(f"expected an action, got {message.kind}")
                return None
            message.fields["t_arrived"] = time.perf_counter()  # read whole, before any delay
            self._inject(message)

    def _inject(self, message: Message) -> None:
        cfg = self.config
        if cfg.drop and self._rng.random() < cfg.drop:
            self.counts.dropped += 1
            return
        delay = cfg.latency_ms
        if cfg.jitter_ms:
            delay += self._rng.uniform(-cfg.jitter_ms, cfg.jitter_ms)
        usable = time.perf_counter() + max(0.0, delay) * 1e-3
        self._queue.append((usable, message))
        self._queue.sort(key=lambda item: item[0])

    def close(self) -> None:
        """Say bye (if connected) and close everything."""
        if self.channel is not None:
            with contextlib.suppress(ConnectionClosedError):
                self.channel.send("bye", {"reason": "done"})
            self.channel.close()
            self.channel = None
        for pending in self._pending:
            pending.close()
        self._pending.clear()
        self.server.close()


def _utf8(token: str) -> bytes:
    """A token's bytes, for a constant-time comparison of any string a hello may carry."""
    return token.encode("utf-8", "surrogatepass")


def _bye(reason: str) -> bytes:
    return encode("bye", {"seq": 0, "t_sent": time.time(), "reason": reason})


__all__ = [
    "HANDSHAKE_S",
    "KEPT_REASONS",
    "MAX_PENDING",
    "Link",
    "LinkCounts",
]
