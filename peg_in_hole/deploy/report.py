"""The control process's report of a run: success, times, deadline misses and the timing
statistics (tick lateness, the observation → action round trip and its legs, the decision
time, each per stage), with the link's counts and every trial's record."""

from __future__ import annotations

from typing import Any

import numpy as np

from peg_in_hole.deploy.clock import lateness_report, stats
from peg_in_hole.deploy.link import KEPT_REASONS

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


def run_report(loop: Any, aborted: str | None = None) -> dict[str, Any]:
    """Success, times, deadline misses and the timing statistics of ``loop``'s run so far
    (a :class:`~peg_in_hole.deploy.control.ControlLoop`, which calls this with itself: its
    records, link, clock and timings; ``aborted``: why it stopped early, or None)."""
    records = loop.records
    counts = loop.link.counts
    ms = [1e3 * v for v in loop.round_trip_s]
    peaks = [r["max_force_n"] for r in records if not r["sim_unstable"]]
    return {
        "trials": len(records),
        "success_rate": float(np.mean([r["is_success"] for r in records])) if records else 0.0,
        "median_time_s": float(np.median([r["time_s"] for r in records])) if records else 0.0,
        "mean_time_s": float(np.mean([r["time_s"] for r in records])) if records else 0.0,
        # a diverged simulation's readings are not forces: counted, not scored
        "p95_peak_force_n": float(np.percentile(peaks, 95)) if peaks else None,
        "sim_unstable_trials": sum(r["sim_unstable"] for r in records),
        "deadline_misses": loop._counts.misses,
        "late_ticks": loop._counts.late_ticks,
        "stale_actions": loop._counts.stale,
        "resends": loop._counts.resends,
        "resumed": loop._counts.resumed,
        "dropped_injected": counts.dropped,
        "protocol_errors": len(counts.protocol_errors),
        "protocol_error_reasons": counts.protocol_errors[:KEPT_REASONS],
        "connections": counts.connections,
        "refused_connections": counts.refused,
        "refused_reasons": counts.refused_reasons[:KEPT_REASONS],
        "bad_tokens": counts.bad_tokens,
        "tick_lateness": lateness_report(loop.clock.lateness_s, loop.tick_s),
        "round_trip_ms": stats(ms),
        "decide_ms": stats([1e3 * v for v in loop.decide_s]),
        **{
            f"{stage}_{name}_ms": stats(
                [1e3 * v for v, s in zip(values, loop.stages, strict=True) if s == stage]
            )
            for stage in ("search", "insertion")
            for name, values in (("round_trip", loop.round_trip_s), ("decide", loop.decide_s))
        },
        **{
            f"{stage}_legs_ms": {
                leg: stats(
                    [
                        1e3 * t[leg]
                        for t, s in zip(loop.legs_s, loop.stages, strict=True)
                        if s == stage and leg in t
                    ]
                )
                for leg in LEGS
            }
            for stage in ("search", "insertion")
        },
        "tick_s": loop.tick_s,
        "spin_ms": 1e3 * loop.clock.spin_s,
        "realtime_scheduling": loop.realtime,
        "latency_ms": loop.link.config.latency_ms,
        "jitter_ms": loop.link.config.jitter_ms,
        "aborted": aborted,
        "records": records,
    }


__all__ = ["LEGS", "run_report", "trip_legs"]
