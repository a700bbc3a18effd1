"""Cost of the fuzzy rewards: one scalar call, and batch throughput.

    python benchmarks/rewards.py [--batch 10000] [--repeat 7]

Targets (issue 2): <= 20 µs per scalar call of each fuzzy reward, >= 1e6 evaluations/s in
batches of 1e4. With simpful installed (``pip install simpful``), it also times simpful's
zero-order Sugeno inference on the same search system and checks that both agree, which is
the measurement behind writing the engine here instead of using a fuzzy-logic library.
"""

from __future__ import annotations

import argparse
import timeit
from collections.abc import Callable

import numpy as np

from peg_in_hole.rewards import (
    PAPER_TABLE_2,
    InsertionReward,
    InsertionRewardConfig,
    SearchReward,
    insertion_fuzzy_reward,
    search_fuzzy_reward,
)


def per_call_us(fn: Callable[[], object], number: int, repeat: int) -> float:
    """Best-of-``repeat`` mean wall time of one call, µs."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def simpful_search() -> Callable[[float, float], float] | None:
    """The search system of Table 1/Table 2 in simpful, or None when simpful is missing."""
    try:
        import simpful as sf
    except ImportError:
        return None
    fs = sf.FuzzySystem(show_banner=False, verbose=False)
    labels = ["VG", "G", "M", "B", "VB"]
    for var, hi in (("dx", 20.0), ("dy", 5.0)):
        step = hi / 4
        sets = [
            sf.TriangleFuzzySet(c - step, c, c + step, term=lab)
            for c, lab in zip([hi - k * step for k in range(5)], labels, strict=True)
        ]
        fs.add_linguistic_variable(var, sf.LinguisticVariable(sets, universe_of_discourse=[0, hi]))
    rules = []
    for i, ly in enumerate(labels):
        for j, lx in enumerate(labels):
            fs.set_crisp_output_value(f"v{i}{j}", PAPER_TABLE_2[i][j])
            rules.append(f"IF (dy IS {ly}) AND (dx IS {lx}) THEN (r IS v{i}{j})")
    fs.add_rules(rules, verbose=False)

    def infer(dx: float, dy: float) -> float:
        fs.set_variable("dx", dx, verbose=False)
        fs.set_variable("dy", dy, verbose=False)
        return float(fs.Sugeno_inference(["r"], verbose=False)["r"])

    return infer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batch", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    n = args.batch
    dx, dy = rng.uniform(-20, 20, n), rng.uniform(-5, 5, n)
    depth, dz = rng.uniform(0, 10, n), rng.uniform(-0.2, 0.8, n)
    force, torque = rng.uniform(0, 150, n), rng.uniform(0, 3, n)
    steps = rng.integers(0, 31, n)
    search, insertion = SearchReward(), InsertionReward()
    traditional = InsertionReward(InsertionRewardConfig(quality="traditional"))

    print(f"scalar call, µs (best of {args.repeat})")
    rows: list[tuple[str, Callable[[], object]]] = [
        ("search_fuzzy_reward(dx, dy)", lambda: search_fuzzy_reward(7.3, 1.9)),
        (
            "insertion_fuzzy_reward(d, dz, F, M)",
            lambda: insertion_fuzzy_reward(4.2, 0.3, 21.0, 0.4),
        ),
        ("SearchReward()(…) all terms", lambda: search(7.3, 1.9, 3, False, False)),
        ("InsertionReward()(…) all terms", lambda: insertion(4.2, 0.3, 21.0, 0.4, 3)),
        ("traditional InsertionReward()(…)", lambda: traditional(4.2, 0.3, 21.0, 0.4, 3)),
    ]
    for name, fn in rows:
        print(f"  {name:<38} {per_call_us(fn, 20_000, args.repeat):8.2f}")

    print(f"batch throughput, evaluations/s (batch {n})")
    batches: list[tuple[str, Callable[[], object]]] = [
        ("search_fuzzy_reward", lambda: search_fuzzy_reward(dx, dy)),
        ("insertion_fuzzy_reward", lambda: insertion_fuzzy_reward(depth, dz, force, torque)),
        ("SearchReward()(…) all terms", lambda: search(dx, dy, steps, False, False)),
        ("InsertionReward()(…) all terms", lambda: insertion(depth, dz, force, torque, steps)),
    ]
    for name, fn in batches:
        seconds = per_call_us(fn, 20, args.repeat) * 1e-6
        print(f"  {name:<38} {n / seconds:12.3e}")

    infer = simpful_search()
    if infer is None:
        print("simpful not installed: library comparison skipped")
        return
    pts = list(zip(dx[:200].tolist(), dy[:200].tolist(), strict=True))
    worst = max(abs(infer(abs(x), abs(y)) - search_fuzzy_reward(x, y)) for x, y in pts)
    us = per_call_us(lambda: infer(7.3, 1.9), 200, args.repeat)
    ours = per_call_us(lambda: search_fuzzy_reward(7.3, 1.9), 20_000, args.repeat)
    print("library comparison, search r² (same Sugeno system, min AND)")
    print(f"  simpful Sugeno_inference, µs/call     {us:8.1f}")
    print(f"  peg_in_hole, µs/call                  {ours:8.2f}   ratio {us / ours:6.0f}x")
    print(f"  largest difference over 200 states    {worst:8.1e}")


if __name__ == "__main__":
    main()
