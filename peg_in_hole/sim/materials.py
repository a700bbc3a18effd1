"""Contact material presets for the peg–hole pair: friction and contact softness."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Material:
    """How a peg–hole pair of one material touches (MuJoCo pair friction, solref, solimp)."""

    name: str
    """Preset name."""
    friction: float
    """Coulomb sliding friction coefficient of the pair."""
    timeconst_s: float
    """solref time constant, s: contact stiffness (smaller is stiffer; >= 2 physics steps)."""
    dampratio: float
    """solref damping ratio (1 is critical)."""
    solimp: tuple[float, float, float]
    """solimp (d0, d_width, width_m): impedance from first contact to full penetration width."""


MATERIALS: dict[str, Material] = {
    # Dry machined aluminium on aluminium. Over-damped contacts (ratio 3, 4 ms): with critical
    # damping and 2 ms a stiff position-servoed arm bounces on landing and chatters on an edge
    # (benchmarks/contact_stability.py). Stiffness goes as 1/(time constant · ratio)².
    "aluminium_6061": Material("aluminium_6061", 0.40, 0.004, 3.0, (0.95, 0.99, 0.0002)),
    # Steel on steel with a light oil film: lower friction. As stiff as aluminium here: a
    # stiffer impedance (solimp 0.97–0.995) chattered in 6–10 of 40 rim landings.
    "steel": Material("steel", 0.30, 0.004, 3.0, (0.95, 0.99, 0.0002)),
    # Nylon on nylon: low friction, softer (more penetration under load).
    "nylon": Material("nylon", 0.25, 0.006, 3.0, (0.9, 0.97, 0.0005)),
}
"""The presets, by name."""


def material(name: str) -> Material:
    """The preset ``name``; unknown names get one line listing the valid ones."""
    try:
        return MATERIALS[name]
    except KeyError:
        raise ValueError(f"material must be one of {tuple(MATERIALS)}, got {name!r}") from None
