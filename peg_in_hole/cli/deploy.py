"""The deployment commands: ``export onnx`` and ``run``."""

from __future__ import annotations

import argparse
import os
import stat
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from peg_in_hole.cli.flags import add_randomize_flags, randomize_changes
from peg_in_hole.config import parse_assignments
from peg_in_hole.deploy.artifacts import STAGE_TASKS, deployed_config, export_assembly
from peg_in_hole.deploy.control_config import ControlProcessConfig, LinkConfig
from peg_in_hole.deploy.run import BACKENDS, RunConfig, run
from peg_in_hole.deploy.ur import URConfig
from peg_in_hole.systems import DEFAULT_SYSTEM, SYSTEMS

TOKEN_ENV = "PEG_IN_HOLE_TOKEN"
"""The environment variable a shared token may come from (or ``--token-file``)."""
FLAGS = {
    name: "--" + name.replace("_", "-")
    for name in (
        *("backend", "trials", "seed", "latency_ms", "jitter_ms", "drop", "host", "port"),
        *("spin_ms", "decision_spin_ms"),
    )
}
"""The ``run`` flag of each config field it sets (an error names the flag)."""


def add_parsers(sub: Any) -> None:
    """``peg-in-hole export onnx`` and ``peg-in-hole run``."""
    export = sub.add_parser("export", help="export the shipped policies for deployment")
    esub = export.add_subparsers(dest="format", required=True)
    onnx = esub.add_parser("onnx", help="both stages' policies and the U-Net as ONNX graphs")
    onnx.add_argument("--out", default="runs/deploy/onnx", help="folder (default %(default)s)")
    onnx.add_argument("--search", help="search model.zip (default: the shipped one)")
    onnx.add_argument("--insertion", help="insertion model.zip (default: the shipped one)")
    onnx.add_argument(
        "--int8",
        action="append",
        default=[],
        choices=tuple(STAGE_TASKS),
        help="store this stage's matrix products' weights as 8-bit integers (repeatable). The "
        "search's default graph, gathering the weights of its nonzero inputs, gains no speed "
        "from it, and its actions move by up to 0.03 (benchmarks/onnx_int8.py, docs/deploy-measurements.md)",
    )
    onnx.add_argument("--system", default=DEFAULT_SYSTEM, choices=tuple(SYSTEMS))
    onnx.set_defaults(func=export_command)

    r = sub.add_parser("run", help="whole assemblies through the decision and control processes")
    r.add_argument("--backend", default="sim", choices=BACKENDS)
    r.add_argument(
        "--system",
        default=DEFAULT_SYSTEM,
        choices=tuple(SYSTEMS),
        help="the method deployed, as `evaluate assembly --system` measures it (default robust)",
    )
    add_randomize_flags(r)
    r.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="an assembly config key on top of the system's (sim backend; repeatable)",
    )
    r.add_argument("--robot-ip", default=URConfig.robot_ip, help="the UR controller (ur backend)")
    r.add_argument("--dry-run", action="store_true", help="ur backend: log commands, no robot")
    r.add_argument("--trials", type=int, default=10, help="assemblies (default 10)")
    r.add_argument("--seed", type=int, default=2024, help="seed of the start states")
    r.add_argument("--latency-ms", type=float, default=0.0, help="injected action latency")
    r.add_argument("--jitter-ms", type=float, default=0.0, help="injected ± jitter of it")
    r.add_argument("--drop", type=float, default=0.0, help="probability an action is dropped")
    r.add_argument("--host", default="127.0.0.1", help="address the control process binds")
    r.add_argument("--port", type=int, default=LinkConfig.port, help="its port (0: any)")
    r.add_argument(
        "--token-file",
        help="file holding the shared token a non-local bind needs (readable by you alone; "
        f"or set {TOKEN_ENV}). The run's own decision process needs none",
    )
    r.add_argument("--token", help=argparse.SUPPRESS)  # refused: it would show in ps
    r.add_argument("--onnx", default="runs/deploy/onnx", help="exported policies' folder")
    r.add_argument(
        "--spin-ms", type=float, help="busy-wait this long before each tick (default: always)"
    )
    r.add_argument(
        "--decision-spin-ms",
        type=float,
        default=0.0,
        help="the decision process polls without sleeping from this long before each "
        "observation is due (default 0: it sleeps until the observation comes)",
    )
    r.add_argument("--json", help="write the report (success, misses, lateness) here")
    r.set_defaults(func=run_command)


def export_command(args: argparse.Namespace) -> int:
    sources = {k: v for k, v in (("search", args.search), ("insertion", args.insertion)) if v}
    config = deployed_config(system=args.system)
    manifest = export_assembly(args.out, sources, config=config, int8=tuple(args.int8))
    for stage, entry in manifest["stages"].items():
        kind = " (int8 weights)" if entry["int8"] else ""
        print(f"{stage}: {entry['source']} -> {args.out}/{entry['onnx']}{kind}")
    print(f"segmenter: {manifest['segmenter']['source']} -> {args.out}/unet.onnx")
    return 0


def shared_token(token_file: str | None, environ: Mapping[str, str]) -> str:
    """The shared token from ``token_file`` (its first line, readable by its owner alone) or
    the :data:`TOKEN_ENV` variable; "" when neither is given."""
    if token_file is None:
        return environ.get(TOKEN_ENV, "").strip()
    path = Path(token_file)
    try:
        mode = path.stat().st_mode
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ValueError(f"--token-file {token_file} cannot be read ({err.strerror})") from None
    except UnicodeDecodeError:
        raise ValueError(f"--token-file {token_file} is not UTF-8 text") from None
    if os.name == "posix" and mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ValueError(
            f"--token-file {token_file} is open to other users (mode {stat.S_IMODE(mode):04o}): "
            f"chmod 600 {token_file}"
        )
    token = text.strip()
    if not token or "\n" in token:
        raise ValueError(f"--token-file {token_file} must hold the token on one line")
    return token


def run_command(args: argparse.Namespace) -> int:
    if args.token is not None:
        raise ValueError(
            "--token VALUE would show in ps and the shell's history: put the token in a file "
            f"(--token-file FILE, chmod 600) or in the {TOKEN_ENV} environment variable"
        )
    link = LinkConfig(
        host=args.host,
        port=args.port,
        token=shared_token(args.token_file, os.environ),
        latency_ms=args.latency_ms,
        jitter_ms=args.jitter_ms,
        drop=args.drop,
        seed=args.seed,
    )
    scenario = {**randomize_changes(args), **parse_assignments(args.set or [])}
    if scenario and args.backend != "sim":
        raise ValueError(
            "--randomize, --tilt-range and --set choose the world the sim backend meets; the "
            f"{args.backend} backend meets the real one"
        )
    config = RunConfig(
        backend=args.backend,
        system=args.system,
        env=tuple(scenario.items()),
        control=ControlProcessConfig(
            link=link, trials=args.trials, seed=args.seed, spin_ms=args.spin_ms
        ),
        onnx=args.onnx,
        ur=URConfig(robot_ip=args.robot_ip),
        dry_run=args.dry_run,
        decision_spin_ms=args.decision_spin_ms,
    )
    try:
        config.validate()
    except ValueError as err:  # "latency_ms must be ..." -> "--latency-ms must be ..."
        name, _, rest = str(err).partition(" ")
        raise ValueError(f"{FLAGS[name]} {rest}" if name in FLAGS else str(err)) from None
    try:
        report = run(config, args.json)
    except RuntimeError as err:  # a process failed: the first line of why
        print(f"error: {err}".splitlines()[0], file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # before the processes started, or a second Ctrl-C
        print("interrupted before the run's report: nothing was written", file=sys.stderr)
        return 130
    print(format_report(report))
    return 0 if report.get("aborted") is None else 3


def format_report(report: dict[str, Any]) -> str:
    """The run's report as a few lines."""
    late = report.get("tick_lateness", {})
    lines = [
        f"backend {report['backend']}{' (dry run: no robot; successes are kinematic only)' if report.get('dry_run') else ''}: "
        f"system {report.get('system', '?')}: {report['trials']} assemblies, success "
        f"{100 * report['success_rate']:.1f}%, mean time {report.get('mean_time_s', 0.0):.2f} s "
        f"(median {report['median_time_s']:.2f} s), p95 peak force "
        + ("–" if report.get("p95_peak_force_n") is None else f"{report['p95_peak_force_n']:.1f} N")
        + (f", {n} diverged" if (n := report.get("sim_unstable_trials")) else ""),
        f"deadline misses {report['deadline_misses']} ({report['late_ticks']} late ticks), "
        f"stale actions {report['stale_actions']}, resends {report['resends']}, "
        f"dropped (injected) {report['dropped_injected']}, protocol errors "
        f"{report['protocol_errors']}",
        f"decision connections {report['connections']}, refused "
        f"{report.get('refused_connections', 0)} (bad token {report.get('bad_tokens', 0)})",
    ]
    if late.get("ticks"):
        lines.append(
            f"tick lateness over {late['ticks']} ticks: p50 {late['p50_ms']:.3f} ms, "
            f"p99 {late['p99_ms']:.3f} ms, max {late['max_ms']:.3f} ms"
        )
    for stage in ("search", "insertion"):
        trip, decide = report.get(f"{stage}_round_trip_ms"), report.get(f"{stage}_decide_ms")
        if trip and decide:
            lines.append(
                f"{stage} observation -> action: p50 {trip['p50']:.2f} ms, p99 "
                f"{trip['p99']:.2f} ms; its decision p50 {decide['p50']:.3f} ms, p99 "
                f"{decide['p99']:.3f} ms"
            )
        legs = {k: v for k, v in (report.get(f"{stage}_legs_ms") or {}).items() if v}
        if legs:
            lines.append(
                "  its legs, p50 / p99 ms: "
                + ", ".join(f"{k} {v['p50']:.3f} / {v['p99']:.3f}" for k, v in legs.items())
            )
    if report.get("aborted"):
        lines.append(f"stopped: {report['aborted']}")
    return "\n".join(lines)
