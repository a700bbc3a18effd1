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
