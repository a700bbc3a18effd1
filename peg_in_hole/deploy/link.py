"""The control process's end of the decision link: a TCP listener, the handshake, a per-tick
liveness check, and the action path with injectable latency, jitter and drops (the ``sim``
backend's test of what a real network and a busy decision process do).

The listener binds ``127.0.0.1`` by default; any other address needs a shared token, which the
decision process's ``hello`` must carry. A frame that breaks the protocol is counted and the
connection reset; the decision process may then connect again.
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

from peg_in_hole.deploy.messages import (
    MAX_BYTES,
    Channel,
    ConnectionClosedError,
    Message,
    ProtocolError,
)

LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")
"""Addresses a listener may bind without a token."""


@dataclass(frozen=True)
class LinkConfig:
    """Where the control process listens, and what the sim backend does to the actions."""

    host: str = "127.0.0.1"
    """Address to bind (a non-local one needs ``token``)."""
    port: int = 47650
    """TCP port (0: any free one)."""
    token: str = ""
    """Shared secret the decision process's hello must carry ("" on a local bind: none)."""
    max_bytes: int = MAX_BYTES
    """Largest frame payload accepted."""
    latency_ms: float = 0.0
    """Injected delay of every action, ms (sim backend)."""
    jitter_ms: float = 0.0
    """Injected uniform jitter of the delay, ± ms (sim backend)."""
    drop: float = 0.0
    """Probability an action is dropped (sim backend)."""
    seed: int = 0
    """Seed of the injected jitter and drops."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        if self.host not in LOCAL_HOSTS and not self.token:
            raise ValueError(
                f"host {self.host!r} is not local: a non-local bind needs a shared --token"
            )
        if not (isinstance(self.port, int) and 0 <= self.port < 65536):
            raise ValueError(f"port must be an integer in [0, 65535], got {self.port!r}")
        for name in ("latency_ms", "jitter_ms"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.drop < 1.0:
            raise ValueError(f"drop must be in [0, 1), got {self.drop!r}")


@dataclass
class LinkCounts:
    """What the link saw over a run."""

    protocol_errors: list[str] = field(default_factory=list)
    connections: int = 0
    losses: int = 0
    dropped: int = 0
    bad_tokens: int = 0


class Link:
    """The listener and the one decision connection it serves at a time."""

    def __init__(self, config: LinkConfig) -> None:
        config.validate()
        self.config = config
        self.counts = LinkCounts()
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
        self.server.listen(1)
        self.port = int(self.server.getsockname()[1])
        """The port bound (the chosen one when ``port`` was 0)."""

    @property
    def connected(self) -> bool:
        return self.channel is not None

    def accept(self, timeout_s: float, welcome: dict[str, Any]) -> bool:
        """Wait up to ``timeout_s`` for a decision process and its hello; True once one is
        connected (a bad token or a bad hello is refused and counted)."""
        end = time.perf_counter() + timeout_s
        while (left := end - time.perf_counter()) > 0:
            ready, _, _ = select.select([self.server], [], [], left)
            if not ready:
                break
            sock, _ = self.server.accept()
            channel = Channel(sock, self.config.max_bytes)
            try:
                hello = channel.receive(timeout_s=max(0.1, min(left, 2.0)))
                if hello.kind != "hello":
                    raise ProtocolError(f"expected hello, got {hello.kind}")
                if not hmac.compare_digest(str(hello["token"]), self.config.token):
                    self.counts.bad_tokens += 1
                    channel.send("bye", {"reason": "bad token"})
                    channel.close()
                    continue
                channel.send("welcome", dict(welcome))
            except (ProtocolError, ConnectionClosedError, TimeoutError) as err:
                self.counts.protocol_errors.append(f"handshake: {err}")
                channel.close()
                continue
            self.channel = channel
            self.counts.connections += 1
            self._queue.clear()
            return True
        return False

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
        ready, _, _ = select.select([channel.sock], [], [], 0)
        if not ready:
            return True
        try:
            data = channel.sock.recv(1, socket.MSG_PEEK | socket.MSG_DONTWAIT)
        except BlockingIOError:
            return True
        except OSError:
            data = b""
        if not data:
            self.drop_connection()
            return False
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
        self.server.close()


LEGS = ("to_decision", "decide", "to_control", "held")
"""The legs of a round trip: the observation from its send until the decision process has it
whole; the decision; the answer from the decision process's send until this process has read
it whole; from then until it is usable (the injected delay, and a hold tick that was running
when it came)."""


def trip_legs(fields: dict[str, Any], sent: float, usable: float) -> dict[str, float]:
    """One round trip's legs from the answer's stamps (none where the answer has none)."""
    if not all(k in fields for k in ("t_received", "t_replied", "t_arrived")):
        return {}
    received, replied, arrived = fields["t_received"], fields["t_replied"], fields["t_arrived"]
    return {
        "to_decision": received - sent,
        "decide": float(fields["decide_s"]),
        "to_control": arrived - replied,
        "held": usable - arrived,
    }


__all__ = ["LEGS", "LOCAL_HOSTS", "Link", "LinkConfig", "LinkCounts", "trip_legs"]
