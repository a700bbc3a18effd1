"""What the bootstrap's replication count costs and how much its bounds move with its seed.

The interval estimates of the tables (peg_in_hole.experiments.statistics, rliable) run arch's
bootstrap one replication at a time in Python. This prints the wall time of one row's IQM
interval at 1,000, 10,000 and 50,000 replications, and the spread of its bounds over five
bootstrap seeds at each count, on a five-seed row with a wide spread (the kind a baseline has).

    python benchmarks/statistics.py
"""

from __future__ import annotations

import time

from peg_in_hole.experiments.statistics import iqm_intervals

ROW = {"row": [0.536, 0.0, 0.7, 0.9, 0.2]}


def main() -> None:
    iqm_intervals(ROW, reps=10)  # the imports (arch, SciPy, pandas) are not the bootstrap's
    print("| replications | s per row | low bound over 5 seeds | high bound over 5 seeds |")
    print("|---|---|---|---|")
    for reps in (1_000, 10_000, 50_000):
        start = time.perf_counter()
        got = [iqm_intervals(ROW, reps=reps, seed=seed)["row"] for seed in range(5)]
        per_row = (time.perf_counter() - start) / 5
        lows = [100 * g.low for g in got]
        highs = [100 * g.high for g in got]
        print(
            f"| {reps:,} | {per_row:.2f} | {min(lows):.2f}–{max(lows):.2f}% "
            f"| {min(highs):.2f}–{max(highs):.2f}% |"
        )


if __name__ == "__main__":
    main()
