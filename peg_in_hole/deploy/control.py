"""The control process: the interaction control layer on the wall clock, serving the decision
process over TCP (paper §4.2's three layers; DESIGN.md, "Deployment").

It runs the whole assembly's control side: the arm behind its backend, the PI force laws, the
interpolation of each action over its ticks, the safety limits and the contact-state hand-off
(the assembly env's stages, their arm paced by a :class:`~peg_in_hole.deploy.clock.TickClock`).
After each policy step it sends the observation, stamped with the tick the answer must apply
from; until an answer for that tick arrives, each due tick holds the compliant pose
(:meth:`~peg_in_hole.control.ComplianceController.hold`): the first late tick is a deadline miss,
and a late action applies from the tick it arrived at, never replayed from the past. An answer
to an older observation is stale and discarded. Without an answer for ``resend_ticks`` the
observation is sent again (a dropped message).

If the decision link is lost, the arm freezes at its last joint targets within the tick; a
decision process that reconnects within ``reconnect_s`` resumes the assembly from where the arm
holds. Otherwise the peg is lifted clear and :class:`DecisionLostError` says what happened.
Asked to stop (the run's parent, on Ctrl-C or a decision process that never came), it lifts
the peg clear at the next step and :class:`RunStoppedError` says where; the trials finished
stay in :meth:`ControlLoop.report`.
"""

from __future__ import annotations

import contextlib
import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from peg_in_hole.control import ComplianceController
from peg_in_hole.deploy.cameras import Cameras, ModelCameras, pack_view
from peg_in_hole.deploy.clock import PacedArm, TickClock, realtime_priority
from peg_in_hole.deploy.control_config import ControlProcessConfig
from peg_in_hole.deploy.link import Link
from peg_in_hole.deploy.messages import ConnectionClosedError
from peg_in_hole.deploy.report import run_report, trip_legs
from peg_in_hole.envs.features import maps_to_dict


class DecisionLostError(RuntimeError):
    """The decision process went away and did not come back in time."""


class RunStoppedError(RuntimeError):
    """The run was asked to stop before its last trial."""


@dataclass
class _Counts:
    misses: int = 0
    late_ticks: int = 0
    stale: int = 0
    resends: int = 0
    resumed: int = 0


class ControlLoop:
    """One run of assemblies on ``env`` (an :class:`~peg_in_hole.envs.assembly.AssemblyEnv`
    whose arm is ``arm``, paced on ``clock``) for the decision process behind ``link``."""

    def __init__(
        self,
        config: ControlProcessConfig,
        env: Any,
        arm: PacedArm,
        clock: TickClock,
        link: Link,
        cameras: Cameras | None = None,
        stop: Callable[[], bool] | None = None,
        notify: Callable[[str, Any], None] | None = None,
    ) -> None:
        config.validate()
        self.config, self.env, self.arm, self.clock, self.link = config, env, arm, clock, link
        self.cameras: Cameras = ModelCameras(env) if cameras is None else cameras
        """Where the search's frames come from (default: the model's rendering)."""
        self.stop_requested: Callable[[], bool] = stop or (lambda: False)
        """Asked between steps, at each resend and while reconnecting: True stops the run
        (the peg lifted clear, :class:`RunStoppedError`)."""
        self.notify: Callable[[str, Any], None] = notify or (lambda kind, value: None)
        """Told ``("connected", count)`` at each welcome and ``("record", record)`` at each
        finished trial (the run's parent keeps them)."""
        control = env.search.controller.config
        self.tick_s, self.ticks_per_step = control.tick_s, control.ticks_per_step
        arm.watch = self._watch
        clock.spin_s = clock.period_s if config.spin_ms is None else config.spin_ms * 1e-3
        self.realtime = realtime_priority() if config.realtime else False
        self.round_trip_s: list[float] = []
        """Each answer's observation → usable action time, s (sent to received, after any
        injected delay)."""
        self.decide_s: list[float] = []
        self.legs_s: list[dict[str, float]] = []
        """Each round trip in its legs (:data:`LEGS`), s; empty for a decision process that
        does not stamp its answers."""
        self.stages: list[str] = []
        """The stage of each answer."""
        self.records: list[dict[str, Any]] = []
        self._counts = _Counts()
        self._obs: dict[str, Any] = {}

    # ------------------------------------------------------------------ ticks
    def controller(self) -> ComplianceController:
        """The active stage's controller."""
        env = self.env
        out: ComplianceController = (
            env.search.controller if env.stage == "search" else env.insertion.controller
        )
        return out

    def _watch(self) -> None:
        if not self.link.alive():
            self.arm.frozen = True  # the motion stops at this tick

    def _measured(self, episode: int, step: int, reset: bool) -> dict[str, Any]:
        """What the next observation message reports: the active stage and its raw
        measurement (the decision process builds the features from it)."""
        raw = [float(v) for v in self.env.last_raw]
        return {
            "episode": episode,
            "step": step,
            "reset": reset,
            "stage": self.env.stage,
            "raw": raw,
        }

    def _welcome(self) -> dict[str, Any]:
        maps = maps_to_dict(self.env.feature_maps)
        return {"tick_s": self.tick_s, "ticks_per_step": self.ticks_per_step, "features": maps}

    # ------------------------------------------------------------------ decisions
    def _send_observation(self) -> tuple[int, int, float]:
        """Send the observation; its ``seq``, the tick its action applies from, when sent."""
        obs, tick, cfg = self._obs, self.clock.tick, self.config
        search = self.env.stage == "search"
        apply_tick = tick + (cfg.search_allowance_ticks if search else cfg.allowance_ticks)
        fields: dict[str, Any] = {
            "tick": tick,
            "apply_tick": apply_tick,
            "episode": obs["episode"],
            "step": obs["step"],
            "reset": obs["reset"],
            "stage": obs["stage"],
            "raw": obs["raw"],
        }
        blob = b""
        if search:  # the cameras' frames; the decision process segments them
            with self.clock.paused() if self.cameras.simulated else contextlib.nullcontext():
                frames = self.cameras.frames()
                views = self.env.search.views
                level = None if views is None else views.level_view(self.env.data)
            name = "frames"
            if level is not None:  # and rectifies their masks onto the measured face
                frames, name = pack_view(frames, *level), "view"
            fields.update(blob_name=name, blob_shape=list(frames.shape))
            blob = frames.tobytes()
        sent = time.perf_counter()
        try:
            seq = self.link.send("observation", fields, blob)
        except ConnectionClosedError:
            self._recover()
            return self._send_observation()
        return seq, apply_tick, sent

    def decide(self) -> np.ndarray:
        """Send the observation and hold the arm until its action is here and its tick due."""
        seq, tick, sent = self._send_observation()
        counts, clock = self._counts, self.clock
        while True:
            message = self.link.poll(clock.due_s(clock.tick))
            if message is None:
                if not self.link.connected:
                    self._recover()
                    seq, tick, sent = self._send_observation()
                elif time.perf_counter() >= clock.due_s(clock.tick):
                    self.controller().hold()
                    if clock.tick - tick >= self.config.resend_ticks:
                        self._stop_if_asked()
                        counts.resends += 1
                        seq, tick, sent = self._send_observation()
                continue
            if message["obs_seq"] != seq:
                counts.stale += 1
                continue
            if message["apply_tick"] != tick:
                self.link.drop_connection(
                    f"action for observation {seq} names tick {message['apply_tick']}, not {tick}"
                )
                continue
            now = time.perf_counter()
            self.round_trip_s.append(now - sent)  # out and back, as usable
            self.legs_s.append(trip_legs(message.fields, sent, now))
            while clock.tick < tick:  # early: it applies from the tick it names
                self.controller().hold()
            late = clock.tick - tick
            if late > 0:
                counts.misses += 1
                counts.late_ticks += late
            self.decide_s.append(float(message["decide_s"]))
            self.stages.append(self.env.stage)
            self._obs["reset"] = False
            return np.asarray(message["action"], dtype=np.float64)

    # ------------------------------------------------------------------ failures
    def _recover(self) -> None:
        """The link is down: hold the arm frozen while waiting for a decision process; resume
        from where the arm holds, or lift the peg clear and raise :class:`DecisionLostError`."""
        arm, clock = self.arm, self.clock
        arm.frozen = True
        end = time.perf_counter() + self.config.reconnect_s
        while not self.link.connected and time.perf_counter() < end:
            self._stop_if_asked()
            wait = max(0.0, clock.due_s(clock.tick) - time.perf_counter())
            if not self.link.accept(wait, self._welcome()):
                self.controller().hold()
        if not self.link.connected:
            tick = clock.tick
            self.lift()
            raise DecisionLostError(
                f"the decision process was lost and did not reconnect within "
                f"{self.config.reconnect_s:g} s: the arm held from tick {tick} of episode "
                f"{self._obs.get('episode')}, the peg was lifted {self.config.lift_mm:g} mm "
                "clear; stopping"
            )
        self._counts.resumed += 1
        self.notify("connected", self.link.counts.connections)
        self.controller().anchor(np.asarray(arm.commanded))
        arm.frozen = False

    def _stop_if_asked(self) -> None:
        """Lift the peg clear and raise :class:`RunStoppedError` if the run is to stop."""
        if not self.stop_requested():
            return
        tick = self.clock.tick
        self.lift()
        raise RunStoppedError(
            f"stopped on request at tick {tick} of episode {self._obs.get('episode')} after "
            f"{len(self.records)} finished trials: the peg was lifted "
            f"{self.config.lift_mm:g} mm clear"
        )

    def lift(self) -> None:
        """Lift the peg straight up by ``lift_mm`` from where the arm holds (position only)."""
        arm, ctrl = self.arm, self.controller()
        arm.watch, arm.frozen = None, False
        q = np.asarray(arm.commanded, dtype=np.float64)
        ctrl.ik.reset(q)
        pos, quat = ctrl.kinematics.forward(q)
        height = self.config.lift_mm * 1e-3
        n = max(1, math.ceil(height / (self.config.lift_speed_mm_s * 1e-3 * self.tick_s)))
        arm.begin_step(n)
        for j in range(1, n + 1):
            ctrl.ik.correct(pos + np.array([0.0, 0.0, height * j / n]), quat)
            arm.command(ctrl.ik.q.tolist())
            arm.advance()

    # ------------------------------------------------------------------ episodes
    def episode(self, number: int, seed: int) -> dict[str, Any]:
        """One whole assembly; its record."""
        env, arm, clock = self.env, self.arm, self.clock
        before = _Counts(**vars(self._counts))
        arm.frozen = False
        first = len(clock.lateness_s)
        start = time.perf_counter()
        env.reset(seed=seed)  # the arm's reset restarts the clock at tick 0
        clock.rebase()  # the reset's own work (touch-off, settling) is not timed
        peak = 0.0
        info: dict[str, Any] = {}
        step = 0
        while True:
            self._obs = self._measured(number, step, reset=step == 0)
            action = self.decide()
            _, _, terminated, truncated, info = env.step(action)
            step += 1
            peak = max(peak, float(info.get("max_force_n", 0.0)))
            if arm.frozen:  # the link went down during the step
                self._obs = self._measured(number, step, reset=False)
                self._recover()
            if terminated or truncated:
                break
            self._stop_if_asked()
        now = vars(self._counts)
        late_ms = clock.lateness_s[first:] * 1e3
        record = {
            "episode": number,
            "seed": int(seed),
            "is_success": bool(info.get("is_success", False)),
            "steps": step,
            "search_steps": int(info.get("search_steps", 0)),
            "ticks": clock.tick,
            "time_s": clock.tick * self.tick_s,
            "wall_s": time.perf_counter() - start,
            "max_force_n": peak,
            "ticks_late_over_1ms": int((late_ms > 1.0).sum()),
            "max_late_ms": float(late_ms.max()) if late_ms.size else 0.0,
            "false_handoff": bool(info.get("false_handoff", False)),
            "sim_unstable": bool(info.get("sim_unstable", False)),
            **{name: now[name] - getattr(before, name) for name in now},
        }
        self.records.append(record)
        self.notify("record", record)
        return record

    def run(self) -> dict[str, Any]:
        """Wait for the decision process, run the trials, say bye; the report."""
        gc.collect()
        gc.freeze()  # what exists now is never scanned again: collections stay short
        end = time.perf_counter() + self.config.connect_s
        while not self.link.accept(min(0.25, end - time.perf_counter()), self._welcome()):
            if self.stop_requested():
                raise RunStoppedError("stopped on request before a decision process connected")
            if time.perf_counter() >= end:
                raise DecisionLostError(
                    f"no decision process connected within {self.config.connect_s:g} s"
                )
        self.notify("connected", self.link.counts.connections)
        rng = np.random.default_rng(self.config.seed)
        for number, seed in enumerate(rng.integers(2**31, size=self.config.trials)):
            if number:
                self._stop_if_asked()
            self.episode(number, int(seed))
        self.link.close()
        return self.report()

    def report(self, aborted: str | None = None) -> dict[str, Any]:
        """Success, times, deadline misses and the timing statistics of the run so far
        (:func:`~peg_in_hole.deploy.report.run_report`)."""
        return run_report(self, aborted)


__all__ = ["ControlLoop", "DecisionLostError", "RunStoppedError"]
