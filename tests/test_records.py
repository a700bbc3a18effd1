"""Bad input and faults of the experiment records (issue 36): cell records, locks, tuning
studies, bundles, ``reproduce`` outside the repository, the README's checks."""

from __future__ import annotations

import json
import multiprocessing
import os
import socket
import time
from pathlib import Path
from typing import Any

import pytest

from peg_in_hole import locks
from peg_in_hole.locks import LockBusyError, process_start

ROUNDS, RACERS = 30, 4


def _race(lock: Path, start: Any, done: Any, wins: Any, slot: int, rounds: int) -> None:
    """One racer: each round, take the stale ``lock`` as the others do; count a win."""
    for round_ in range(rounds):
        start.wait()
        try:
            locks.acquire(lock, "raced")
            wins[round_ * RACERS + slot] = 1
        except LockBusyError:
            pass
        done.wait()  # the winner keeps its lock until every racer has tried


def test_of_several_processes_taking_one_stale_lock_at_once_exactly_one_wins(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    lock = tmp_path / "lock"
    read = locks.holder

    def slow_holder(path: Path) -> dict[str, object] | None:
        found = read(path)
        time.sleep(0.01)  # widen the window between finding the lock stale and replacing it
        return found

    monkeypatch.setattr(locks, "holder", slow_holder)  # the forked racers inherit it
    context = multiprocessing.get_context("fork")
    start, done = context.Barrier(RACERS + 1), context.Barrier(RACERS + 1)
    wins = context.Array("i", ROUNDS * RACERS)
    racers = [
        context.Process(target=_race, args=(lock, start, done, wins, k, ROUNDS))
        for k in range(RACERS)
    ]
    for racer in racers:
        racer.start()
    # stale: this process's id with another start time (an id reused by another process)
    stale = {"host": socket.gethostname(), "pid": os.getpid(), "start": "0"}
    if process_start(os.getpid()) is None:
        stale = {"host": socket.gethostname(), "pid": 2**22 + 1, "start": None}  # no process
    try:
        for _ in range(ROUNDS):
            lock.write_text(json.dumps(stale))
            start.wait(timeout=30)
            done.wait(timeout=30)
    finally:
        for racer in racers:
            racer.join(timeout=30)
            if racer.is_alive():
                racer.kill()
    per_round = [sum(wins[r * RACERS : (r + 1) * RACERS]) for r in range(ROUNDS)]
    assert per_round == [1] * ROUNDS
