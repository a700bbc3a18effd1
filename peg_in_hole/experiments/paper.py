"""The paper's published numbers, to print beside ours (Li et al., §5)."""

from __future__ import annotations

TABLE_4: dict[str, tuple[float, ...]] = {
    "DDPG": (0.96, 1.00, 0.94, 0.94, 0.86, 0.94),
    "PPO": (1.00, 0.98, 0.98, 1.00, 1.00, 0.992),
    "SAC": (0.57, 0.62, 0.61, 0.61, 0.49, 0.58),
    "TD3": (0.49, 0.55, 0.58, 0.47, 0.53, 0.524),
    "Adaptive impedance control": (0.96, 0.96, 0.89, 0.97, 0.97, 0.95),
}
"""Table 4: insertion success per experiment (group of 50) and the average."""

LATENCY_MS = {
    "state normalization": 0.003,
    "policy inference": 32.75,
    "force-control execution": 65.00,
    "end-to-end cycle": 97.78,
}
"""§5.3: latency of each stage of one control cycle, ms."""


def paper_row(label: str, rates: tuple[float, ...]) -> str:
    """A Markdown table row of per-group success rates and their average, as percentages."""
    cells = [label, *(f"{100 * r:.1f}%" for r in rates)]
    return "| " + " | ".join(cells) + " | – | – | – | – |"


TABLE_6: dict[str, tuple[float, ...]] = {
    "search_success": (1.00, 1.00, 1.00, 1.00, 1.00, 1.00),
    "insertion_success": (0.98, 0.98, 1.00, 0.96, 0.98, 0.98),
    "assembly_time_s": (5.47, 5.86, 5.96, 5.73, 5.57, 5.72),
}
"""Table 6: the whole assembly in simulation, per experiment (group of 50) and the average."""
FIG_17_STEPS = (15, 25)
"""Fig. 17: where the paper's total assembly steps (search + insertion) concentrate."""

TABLE_8: dict[str, float] = {
    "triangle, 0.5 mm, aluminium": 0.990,
    "triangle, 0.3 mm, nylon": 0.806,
    "square, 0.5 mm, aluminium": 0.994,
    "square, 0.3 mm, nylon": 0.800,
}
"""Table 8 (real robot): assembly success by shape, clearance and material."""
TABLE_9: dict[str, tuple[float, ...]] = {
    "search_success": (1.00, 1.00, 1.00, 1.00, 1.00, 1.00),
    "insertion_success": (0.94, 1.00, 0.98, 0.96, 0.92, 0.96),
    "assembly_time_s": (6.30, 6.65, 6.44, 6.64, 6.57, 6.496),
}
"""Table 9: the whole assembly under a random hole pose (tilt within ±10° about x), per
experiment (group of 50) and the average; peak 70 N and 3.5 N·m in the text."""
TABLE_10: dict[str, float] = {
    "square, 1.0 mm": 0.986,
    "triangle, 1.0 mm": 0.806,
    "cylinder, 0.204 mm": 0.973,
    "cylinder, 0.44 mm": 1.000,
}
"""Table 10: success by shape and clearance (average steps 12.5, 10.0, 12.1, 12.0; times
7.11, 6.04, 7.13, 6.44 s)."""


FIG_15 = {"fuzzy reward": 0.938, "traditional reward": 0.86}
"""Fig. 15's ablation: the success rates the paper reports for it (in its Table 11)."""
