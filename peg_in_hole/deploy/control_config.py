"""The control process's configs, each with a ``validate`` that names the first field out of
range in one line: :class:`LinkConfig` (where it listens, the shared token, what the ``sim``
backend does to the actions) and :class:`ControlProcessConfig` (its trials, its timing and what
it does when things fail)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from peg_in_hole.deploy.messages import MAX_BYTES

LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")
"""Addresses a listener may bind without a token."""
HELLO_BYTES = 4096
"""Largest hello payload accepted (a hello is some 100 bytes)."""
MAX_DELAY_MS = 1000.0
"""Largest injected latency or jitter, ms (the sim backend's test of a network, not a stall:
longer than the reconnect window is a lost decision process)."""
MAX_SEED = 2**32 - 1
"""Largest seed accepted."""
MAX_TRIALS = 1_000_000
"""Most trials one run may ask for."""


@dataclass(frozen=True)
class LinkConfig:
    """Where the control process listens, and what the sim backend does to the actions."""

    host: str = "127.0.0.1"
    """Address to bind (a non-local one needs ``token``)."""
    port: int = 47650
    """TCP port (0: any free one)."""
    token: str = ""
    """Shared secret a decision process elsewhere may carry in its hello (a non-local bind
    needs one). Never written out: a run's report shows it redacted."""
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
                f"host {self.host!r} is not local: a non-local bind needs a shared token "
                "(--token-file FILE or the PEG_IN_HOLE_TOKEN environment variable)"
            )
        if not isinstance(self.token, str):
            raise ValueError("token must be a string")
        if not (_is_int(self.port) and 0 <= self.port < 65536):
            raise ValueError(f"port must be an integer in [0, 65535], got {self.port!r}")
        for name in ("latency_ms", "jitter_ms"):
            value = getattr(self, name)
            if not (_is_number(value) and 0 <= value <= MAX_DELAY_MS):
                raise ValueError(
                    f"{name} must be a number in [0, {MAX_DELAY_MS:g}] ms, got {value!r}"
                )
        if not (_is_number(self.drop) and 0.0 <= self.drop < 1.0):
            raise ValueError(f"drop must be in [0, 1), got {self.drop!r}")
        if not (_is_int(self.seed) and 0 <= self.seed <= MAX_SEED):
            raise ValueError(f"seed must be an integer in [0, {MAX_SEED}], got {self.seed!r}")
        if not (_is_int(self.max_bytes) and HELLO_BYTES <= self.max_bytes <= 1 << 30):
            raise ValueError(
                f"max_bytes must be an integer in [{HELLO_BYTES}, {1 << 30}], got {self.max_bytes!r}"
            )


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: object) -> bool:
    """A finite int or float (not a bool)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class ControlProcessConfig:
    """The control process's run: its link, the trials, and what it does when things fail."""

    link: LinkConfig = field(default_factory=LinkConfig)
    """Where it listens; the sim backend's injected latency, jitter and drops."""
    trials: int = 10
    """Whole assemblies to run."""
    seed: int = 2024
    """Seed of the trials' start states."""
    connect_s: float = 120.0
    """How long to wait for the first decision process."""
    reconnect_s: float = 2.0
    """How long a lost decision process may take to come back, holding the arm meanwhile."""
    resend_ticks: int = 25
    """Ticks past its due tick without an answer after which the observation is sent again."""
    allowance_ticks: int = 1
    """Ticks the decision process has for an insertion action: it applies from the tick
    after the observation plus these (0: the very next tick, due 5 ms after the last one
    began at 200 Hz, which the step's own reward and observation work already eats into)."""
    search_allowance_ticks: int = 5
    """The same for a search action, which waits for the U-Net on two camera frames."""
    lift_mm: float = 30.0
    """How far the peg is lifted when the run stops on a lost decision process."""
    lift_speed_mm_s: float = 50.0
    """The lift's speed."""

    spin_ms: float | None = None
    """How long before each tick the loop stops sleeping and busy-waits, ms (None: the whole
    period, a core to itself; here a sleep wakes more than 1 ms late on a few ticks in a
    hundred, docs/deploy.md)."""
    realtime: bool = False
    """Ask for real-time (SCHED_FIFO) scheduling of the control process where the OS allows it
    (the report says whether it did). Give it a ``spin_ms`` shorter than the period: a FIFO
    process that never sleeps is throttled by the kernel for 50 ms of every second."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        self.link.validate()
        if self.spin_ms is not None and not (_is_number(self.spin_ms) and 0 <= self.spin_ms <= 100):
            raise ValueError(
                f"spin_ms must be None or a number in [0, 100] ms, got {self.spin_ms!r}"
            )
        if not (_is_int(self.trials) and 1 <= self.trials <= MAX_TRIALS):
            raise ValueError(f"trials must be an integer in [1, {MAX_TRIALS}], got {self.trials!r}")
        if not (_is_int(self.seed) and 0 <= self.seed <= MAX_SEED):
            raise ValueError(f"seed must be an integer in [0, {MAX_SEED}], got {self.seed!r}")
        for name in ("resend_ticks", "allowance_ticks", "search_allowance_ticks"):
            value = getattr(self, name)
            least = 1 if name == "resend_ticks" else 0
            if not (_is_int(value) and least <= value <= 1000):
                raise ValueError(f"{name} must be an integer in [{least}, 1000], got {value!r}")
        for name, most in (
            ("connect_s", 3600.0),
            ("reconnect_s", 60.0),
            ("lift_mm", 100.0),
            ("lift_speed_mm_s", 250.0),
        ):
            value = getattr(self, name)
            if not (_is_number(value) and 0 < value <= most):
                raise ValueError(f"{name} must be a number in (0, {most:g}], got {value!r}")


__all__ = [
    "HELLO_BYTES",
    "LOCAL_HOSTS",
    "MAX_DELAY_MS",
    "MAX_SEED",
    "MAX_TRIALS",
    "ControlProcessConfig",
    "LinkConfig",
]
