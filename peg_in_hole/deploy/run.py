"""``peg-in-hole run``: whole assemblies through the decision and the control process.

:func:`run` exports the shipped policies to ONNX where the folder lacks them (or they are of
other models), starts the control process (it binds its port and builds the arm's backend,
:mod:`peg_in_hole.deploy.backends`), then the decision process, and waits for the control
process's report: success, times, deadline misses and the timing statistics (tick lateness,
observation → action round trip, decision time). Both are separate OS processes (``multiprocessing``'s spawn) talking over TCP.

The control process serves only the decision process this run started: each run makes a fresh
secret and hands it to both children in their spawn arguments (a pipe, not the command line or
the environment); any other connection is refused and counted. The children ignore Ctrl-C: the
parent asks the control process to stop, which lifts the peg clear and reports the trials
finished so far, and the parent writes that report. A decision process that dies is the control
process's to handle (its reconnect window, the lift, the report); the parent then writes the
report with why it stopped.
"""

from __future__ import annotations

import contextlib
import json
import math
import multiprocessing as mp
import queue
import secrets
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field, replace
from importlib import metadata
from importlib.util import find_spec
from pathlib import Path
from typing import Any

from peg_in_hole.deploy.artifacts import ensure_onnx
from peg_in_hole.deploy.backends import sim_env, ur_env
from peg_in_hole.deploy.control import ControlLoop, DecisionLostError, RunStoppedError
from peg_in_hole.deploy.control_config import ControlProcessConfig
from peg_in_hole.deploy.decision import DecisionConfig, decision_process
from peg_in_hole.deploy.link import Link
from peg_in_hole.deploy.ur import URArm, URConfig
from peg_in_hole.io import check_writable, write_json
from peg_in_hole.processes import require_main_guard
from peg_in_hole.provenance import provenance
from peg_in_hole.systems import DEFAULT_SYSTEM
from peg_in_hole.systems import system as get_system

BACKENDS = ("sim", "ur")
"""The arms behind the control process."""
STOP_S = 30.0
"""How long the control process has, once asked to stop, to lift the peg and report, s."""
LIFT_MARGIN_S = 10.0
"""How long past a lost decision process's reconnect window the control process has for the
lift and its report before the parent asks it to stop, s."""
REDACTED = "<redacted>"
"""What a report's config shows for a token."""


@dataclass(frozen=True)
class RunConfig:
    """One ``peg-in-hole run``."""

    backend: str = "sim"
    """``sim`` (MuJoCo at wall-clock pace) or ``ur`` (ur_rtde; see ``deploy/ur.py``)."""
    control: ControlProcessConfig = field(default_factory=ControlProcessConfig)
    """The control process: link, trials, seed, failure handling."""
    onnx: str = "runs/deploy/onnx"
    """Folder of the exported policies (exported there when missing)."""
    system: str = DEFAULT_SYSTEM
    """The system deployed (:mod:`peg_in_hole.systems`): what ``evaluate assembly --system``
    measures, run through the two processes."""
    env: tuple[tuple[str, Any], ...] = ()
    """Dotted ``AssemblyEnvConfig`` keys on top of the system's (the scenario on the sim
    backend: randomization, tilt, part)."""
    ur: URConfig = field(default_factory=URConfig)
    """The ``ur`` backend's robot and streaming settings."""
    dry_run: bool = False
    """``ur`` backend: log the command stream to ``dry_run_log`` instead of a robot."""
    dry_run_log: str = "runs/deploy/dry_run.jsonl"
    """Where the dry run writes the commands it would send."""
    decision_spin_ms: float = 0.0
    """The decision process's :attr:`~peg_in_hole.deploy.decision.DecisionConfig.spin_ms`."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.backend!r}")
        get_system(self.system)
        self.control.validate()
        if not (math.isfinite(self.decision_spin_ms) and 0 <= self.decision_spin_ms <= 50):
            raise ValueError(
                f"decision_spin_ms must be in [0, 50] ms, got {self.decision_spin_ms!r}"
            )


def control_main(config: RunConfig, secret: str, out: Any, stop: Any) -> None:
    """The control process: bind, report the port on ``out``, serve, put the report there.
    ``secret``: what the run's own decision process's hello carries; ``stop``: an event the
    parent sets to end the run early (the peg lifted clear, the trials finished reported)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and says stop
    try:
        link = Link(config.control.link, secret)
    except ValueError as err:
        out.put(("refused", str(err)))
        return
    out.put(("port", link.port))
    loop, arm = None, None
    try:
        try:
            if config.backend == "sim":
                env, arm = sim_env(config.env, config.system)
            else:
                log = config.dry_run_log if config.dry_run else None
                env, arm = ur_env(config.env, config.system, config.ur, log)
            loop = ControlLoop(
                config.control,
                env,
                arm,
                arm.clock,
                link,
                stop=stop.is_set,
                notify=lambda kind, value: out.put((kind, value)),
            )
        except ValueError as err:  # the backend refused its input (a robot not reachable)
            out.put(("refused", str(err)))
            return
        out.put(("report", loop.run()))
    except (DecisionLostError, RunStoppedError) as err:
        out.put(("report", loop.report(aborted=str(err)) if loop else {"aborted": str(err)}))
    except Exception as err:  # the parent prints one line; the trace goes with it
        trace = traceback.format_exc()
        if loop is None:
            out.put(("error", f"{type(err).__name__}: {err}\n{trace}"))
        else:  # the trials finished stay
            report = loop.report(
                aborted=f"the control process failed ({type(err).__name__}: {err}); the arm "
                "stopped where it was"
            )
            out.put(("report", {**report, "traceback": trace}))
    finally:
        link.close()
        if arm is not None and isinstance(arm.inner, URArm):
            arm.inner.close()  # stop servoing and the robot's control script


def run(
    config: RunConfig,
    json_path: str | Path | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Run the trials through the two processes; the control process's report (written to
    ``json_path`` when given, also when the run stopped early: its ``aborted`` says why).
    ``progress`` is called with each finished trial's record as it comes."""
    config.validate()
    if json_path is not None:
        check_writable(None, json_path)  # before the work, not after it
    if config.backend == "ur" and config.dry_run:
        check_writable(None, config.dry_run_log)
    if config.backend == "ur" and not config.dry_run and find_spec("rtde_control") is None:
        raise ValueError("backend 'ur' needs ur_rtde: pip install 'peg_in_hole[ur]' (or --dry-run)")
    folder = ensure_onnx(config.onnx, config.env, config.system)
    secret = secrets.token_hex(32)  # this run's: only its own decision process knows it
    require_main_guard("the deployment's two processes (spawn)")
    ctx = mp.get_context("spawn")
    results, stop = ctx.Queue(), ctx.Event()
    control = ctx.Process(target=control_main, args=(config, secret, results, stop), name="control")
    children = [control]
    try:
        with _ctrl_c_deferred() as interrupted:
            _start(control)
            report = _supervise(
                config, folder, secret, ctx, results, stop, children, interrupted, progress
            )
    except BaseException as err:  # a second Ctrl-C ends both at once
        for child in children if isinstance(err, KeyboardInterrupt) else children[1:]:
            child.kill()  # the decision process: nothing of it to keep
        raise
    finally:
        for child in children:  # the control process ends itself (its robot's script too)
            child.join(timeout=10)
            if child.is_alive():
                child.kill()
                child.join()
    report["system"] = config.system
    report["backend"] = config.backend
    report["dry_run"] = config.backend == "ur" and config.dry_run
    report["config"] = redacted(config)
    report["onnx_manifest"] = json.loads((folder / "manifest.json").read_text())
    report.update(provenance())
    report["versions"]["onnxruntime"] = metadata.version("onnxruntime")
    if json_path is not None:
        write_json(json_path, report)
    return report


def _supervise(
    config: RunConfig,
    folder: Path,
    secret: str,
    ctx: Any,
    results: Any,
    stop: Any,
    children: list[Any],
    interrupted: threading.Event,
    progress: Callable[[dict[str, Any]], None] | None,
) -> dict[str, Any]:
    """Start the decision process once the control process has its port, and wait for the
    control process's report; ask it to stop on Ctrl-C, or when the decision process is gone
    and the control process has not ended the run itself. Its report, ``aborted`` prefixed
    with the parent's reason."""
    control, decision = children[0], None
    why: str | None = None  # the parent's reason the run stopped early
    connected = False
    finished = 0
    stop_by = kill_by = math.inf
    while True:
        now = time.monotonic()
        if interrupted.is_set() and why is None:
            why = "interrupted (Ctrl-C)"
        if why is not None and kill_by == math.inf and (now >= stop_by or interrupted.is_set()):
            stop.set()
            kill_by = now + STOP_S
        if now >= kill_by:
            control.kill()
            raise RuntimeError(
                f"the control process did not stop within {STOP_S:g} s of being asked ({why}); "
                "it was killed, the peg not lifted"
            )
        try:
            kind, value = results.get(timeout=0.2)
        except queue.Empty:
            kind, value = "", None
        if kind == "port":
            if why is None:  # (interrupted before: the control process stops unconnected)
                decision = _decision(config, folder, secret, int(value), ctx)
                _start(decision)
                children.append(decision)
        elif kind == "connected":
            connected = True
        elif kind == "record":
            finished += 1
            if progress is not None:
                progress(dict(value))
        elif kind == "report":
            report = dict(value)
            if why is not None and report.get("aborted"):
                report["aborted"] = f"{why}; {report['aborted']}"
            return report
        elif kind == "refused":
            raise ValueError(value)
        elif kind == "error":
            raise RuntimeError(f"control process: {value}")
        elif not control.is_alive():
            with contextlib.suppress(queue.Empty):  # its last words, if they came late
                results.put(results.get(timeout=1.0))
                continue
            raise RuntimeError(
                f"the control process died (exit status {control.exitcode}) without a report, "
                f"after {finished} finished trials"
            )
        elif why is None and decision is not None and decision.exitcode not in (None, 0):
            why = _exit_text(decision.exitcode)
            # connected: the control process holds for the reconnect window, lifts, reports;
            # never connected: nothing to wait for
            stop_by = now + (config.control.reconnect_s + LIFT_MARGIN_S if connected else 0.0)


def _decision(config: RunConfig, folder: Path, secret: str, port: int, ctx: Any) -> Any:
    """The decision process for the control process at ``port`` (not started)."""
    host = config.control.link.host
    decision_cfg = DecisionConfig(
        host={"0.0.0.0": "127.0.0.1", "::": "::1"}.get(host, host),
        port=port,
        token=secret,
        onnx=str(folder),
        spin_ms=config.decision_spin_ms,
    )
    return ctx.Process(target=decision_process, args=(decision_cfg,), name="decision")


def _exit_text(code: int) -> str:
    """What a decision process's exit status says."""
    if code < 0:
        with contextlib.suppress(ValueError):
            return f"the decision process was killed by {signal.Signals(-code).name}"
        return f"the decision process was killed by signal {-code}"
    return f"the decision process exited with status {code} (its message is above)"


def _start(process: Any) -> None:
    """Start ``process`` with Ctrl-C ignored from its first instruction (a spawned child keeps
    an ignored SIGINT; the parent tells it when to stop)."""
    if threading.current_thread() is not threading.main_thread():
        process.start()
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        process.start()
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def _ctrl_c_deferred() -> Iterator[threading.Event]:
    """Turn the first Ctrl-C into an event the run polls (the run then stops cleanly); a
    second raises ``KeyboardInterrupt``. Off the main thread, an event never set."""
    interrupted = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield interrupted
        return

    def handler(signum: int, frame: Any) -> None:
        if interrupted.is_set():
            raise KeyboardInterrupt
        interrupted.set()

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield interrupted
    finally:
        signal.signal(signal.SIGINT, previous)


def redacted(config: RunConfig) -> dict[str, Any]:
    """``config`` as a report writes it: a token shows as :data:`REDACTED`."""
    out = asdict(config)
    link = out["control"]["link"]
    if link["token"]:
        link["token"] = REDACTED
    return out


def with_link(config: RunConfig, **changes: Any) -> RunConfig:
    """``config`` with link fields changed."""
    control = replace(config.control, link=replace(config.control.link, **changes))
    return replace(config, control=control)


__all__ = [
    "BACKENDS",
    "REDACTED",
    "RunConfig",
    "control_main",
    "redacted",
    "run",
    "with_link",
]
