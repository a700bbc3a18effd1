"""A run's refusals and early ends (deploy/run.py, cli/deploy.py): the token flag, absurd
values and an unwritable report refused in one line before the run, an unreachable robot one
line from the control process, a local racer refused for a whole run without the token written,
and a run that stops early (a killed decision process, Ctrl-C) reporting its finished trials."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import queue
import signal
import socket
import sys
import threading
import time
import types
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from test_deploy_security import SECRET, _connect, _hello

from peg_in_hole.cli import main
from peg_in_hole.cli.deploy import TOKEN_ENV, shared_token
from peg_in_hole.deploy.control_config import ControlProcessConfig, LinkConfig
from peg_in_hole.deploy.run import REDACTED, RunConfig, control_main, run
from peg_in_hole.deploy.ur import URConfig, connect_robot


# ---------------------------------------------------------------------------- the token
def test_the_token_flag_is_refused_and_a_token_file_must_be_private(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    assert main(["run", "--token", "hunter2"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--token-file" in err and TOKEN_ENV in err and len(err.splitlines()) == 1
    token = tmp_path / "token"
    token.write_text("s3cret\n")
    token.chmod(0o644)
    assert main(["run", "--token-file", str(token)]) == 2
    assert "chmod 600" in capsys.readouterr().err
    token.chmod(0o600)
    assert shared_token(str(token), {}) == "s3cret"
    assert shared_token(None, {TOKEN_ENV: "from-env\n"}) == "from-env"
    assert shared_token(None, {}) == ""
    with pytest.raises(ValueError, match="cannot be read"):
        shared_token(str(tmp_path / "none"), {})


# ---------------------------------------------------------------------------- bad values
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--latency-ms", "inf"], "--latency-ms must be a number in [0, 1000] ms, got inf"),
        (["--latency-ms", "nan"], "--latency-ms must be a number in [0, 1000] ms, got nan"),
        (["--latency-ms", "1e9"], "--latency-ms must be a number in [0, 1000] ms"),
        (["--jitter-ms", "inf"], "--jitter-ms must be a number in [0, 1000] ms, got inf"),
        (["--jitter-ms", "-1"], "--jitter-ms must be a number in [0, 1000] ms"),
        (["--drop", "nan"], "--drop must be in [0, 1), got nan"),
        (["--seed", "-1"], "--seed must be an integer in [0, 4294967295], got -1"),
        (["--seed", str(2**40)], "--seed must be an integer in [0, 4294967295]"),
        (["--trials", "100000000"], "--trials must be an integer in [1, 1000000]"),
        (["--port", "70000"], "--port must be an integer in [0, 65535], got 70000"),
        (["--spin-ms", "inf"], "--spin-ms must be None or a number in [0, 100] ms, got inf"),
        (["--decision-spin-ms", "inf"], "--decision-spin-ms must be in [0, 50] ms, got inf"),
    ],
)
def test_a_non_finite_or_absurd_timing_flag_is_refused_in_one_line(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    start = time.monotonic()
    assert main(["run", *argv]) == 2
    assert time.monotonic() - start < 5.0  # refused before anything starts
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("kind", ["parent is a file", "path is a folder"])
def test_a_json_that_cannot_be_written_is_refused_before_the_run(
    tmp_path: Path, kind: str, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "blocker"
    if kind == "parent is a file":
        blocker.write_text("")
        path = blocker / "report.json"
    else:
        blocker.mkdir()
        path = blocker
    start = time.monotonic()
    assert main(["run", "--onnx", str(tmp_path / "never-made"), "--json", str(path)]) == 2
    assert time.monotonic() - start < 5.0 and not mp.active_children()
    assert not (tmp_path / "never-made").exists()  # no export, no run
    err = capsys.readouterr().err.strip()
    assert str(blocker) in err and len(err.splitlines()) == 1


# ---------------------------------------------------------------------------- the robot
@pytest.fixture
def unreachable_robot(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """ur_rtde's two modules, their interfaces timing out as on an address nobody answers."""

    def timing_out(ip: str) -> None:
        raise TimeoutError("timed out")

    for name, cls in (
        ("rtde_receive", "RTDEReceiveInterface"),
        ("rtde_control", "RTDEControlInterface"),
    ):
        module = types.ModuleType(name)
        setattr(module, cls, timing_out)
        monkeypatch.setitem(sys.modules, name, module)
    yield


def test_an_unreachable_robot_is_one_line_from_the_control_process(
    unreachable_robot: None,
) -> None:
    with pytest.raises(
        ValueError, match=r"cannot reach the robot at 10\.255\.255\.1 \(timed out\)"
    ):
        connect_robot(URConfig(robot_ip="10.255.255.1"))
    config = RunConfig(
        backend="ur",
        ur=URConfig(robot_ip="10.255.255.1"),
        control=ControlProcessConfig(link=LinkConfig(port=0)),
    )
    out: queue.Queue[tuple[str, Any]] = queue.Queue()
    previous = signal.getsignal(signal.SIGINT)
    try:
        control_main(config, SECRET, out, threading.Event())
    finally:
        signal.signal(signal.SIGINT, previous)
    assert out.get_nowait()[0] == "port"
    kind, message = out.get_nowait()
    assert kind == "refused" and message.startswith("cannot reach the robot at 10.255.255.1")
    assert "\n" not in message


# ---------------------------------------------------------------------------- whole runs
def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _config(onnx_dir: Path, trials: int, **link: Any) -> RunConfig:
    # sleeps between ticks: the test machine's cores are shared
    control = ControlProcessConfig(link=LinkConfig(**link), trials=trials, seed=7, spin_ms=1.5)
    return RunConfig(control=control, onnx=str(onnx_dir))


def _child(name: str) -> Any:
    return next(p for p in mp.active_children() if p.name == name)


def test_a_local_racer_is_refused_for_the_whole_run_and_the_token_never_written(
    onnx_dir: Path, tmp_path: Path
) -> None:
    port = _free_port()
    done = threading.Event()
    attempts = [0]

    def racer() -> None:  # connects as fast as it can, with the empty and the shared token
        while not done.is_set():
            try:
                with _connect(port) as sock:
                    sock.sendall(_hello("" if attempts[0] % 2 else "wrong"))
                    attempts[0] += 1
                    sock.recv(64)
            except OSError:
                time.sleep(0.01)

    threading.Thread(target=racer, daemon=True).start()
    path = tmp_path / "report.json"
    try:
        report = run(_config(onnx_dir, 1, port=port, token="shared-s3cret"), path)
    finally:
        done.set()
    assert report["aborted"] is None and report["trials"] == 1
    assert report["connections"] == 1 and report["refused_connections"] >= 1
    text = path.read_text()
    assert "shared-s3cret" not in text
    assert json.loads(text)["config"]["control"]["link"]["token"] == REDACTED
    assert attempts[0] >= 1


def test_a_killed_decision_process_leaves_the_report_of_the_finished_trials(
    onnx_dir: Path, tmp_path: Path
) -> None:
    killed: dict[str, float] = {}

    def kill_after_the_first(record: dict[str, Any]) -> None:
        if not killed:
            os.kill(_child("decision").pid, signal.SIGKILL)
            killed["at"] = time.monotonic()

    path = tmp_path / "report.json"
    report = run(_config(onnx_dir, 3, port=0), path, progress=kill_after_the_first)
    took = time.monotonic() - killed["at"]
    assert report["trials"] == len(report["records"]) >= 1
    aborted = report["aborted"]
    assert aborted.startswith("the decision process was killed by SIGKILL; ")
    assert "did not reconnect within 2 s" in aborted and "lifted 30 mm clear" in aborted
    assert json.loads(path.read_text())["aborted"] == aborted
    assert took < 30.0  # the reconnect window, the lift, the report


def test_ctrl_c_stops_the_run_and_writes_the_partial_report_without_tracebacks(
    onnx_dir: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    sent: dict[str, float] = {}

    def ctrl_c_after_the_first(record: dict[str, Any]) -> None:
        if not sent:  # as a terminal does: to the parent and both children
            for pid in (os.getpid(), _child("control").pid, _child("decision").pid):
                os.kill(pid, signal.SIGINT)
            sent["at"] = time.monotonic()

    path = tmp_path / "report.json"
    report = run(_config(onnx_dir, 3, port=0), path, progress=ctrl_c_after_the_first)
    took = time.monotonic() - sent["at"]
    assert report["trials"] == len(report["records"]) >= 1
    assert report["trials"] < 3
    assert report["aborted"].startswith("interrupted (Ctrl-C); stopped on request")
    assert "lifted 30 mm clear" in report["aborted"]
    assert json.loads(path.read_text())["trials"] == report["trials"]
    assert took < 20.0  # not the remaining trials
    err = capfd.readouterr().err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
