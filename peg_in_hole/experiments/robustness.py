"""The paper's robustness results as runner specs (§5.3): Table 8 (shapes, clearances and
materials; a real-robot table in the paper, here in simulation with domain randomization on),
Table 9 (the whole assembly under a random hole tilt) and Table 10 (shapes and clearances).
Every cell evaluates a policy that needs no training here, on 5 groups × 50 trials of the
evaluation seed, beside the classical baseline on the same trials.
"""

from __future__ import annotations

from typing import Any

from peg_in_hole.experiments.cells import Cell, Spec
from peg_in_hole.experiments.paper import TABLE_8, TABLE_9, TABLE_10
from peg_in_hole.sim.randomize import randomize_keys

ROBUST_TRAINING: dict[str, Any] = {
    "init_from": "bundled",
    "seed": 21,
    "timesteps": 200_000,
    **{f"env.{key}": value for key, value in randomize_keys().items()},
    "env.randomize.clearance_mm": (0.1, 1.0),
}
"""The robust insertion policy's training (on the insertion task's defaults): from the shipped
nominal policy, with the default randomization and a clearance drawn in 0.1-1.0 mm per
episode (``benchmarks/train_robust.py`` runs it and times it)."""

POLICIES = (
    ("PPO (shipped)", "bundled"),
    ("PPO robust (shipped)", "robust"),
    ("adaptive impedance", "impedance"),
)
"""The rows of every case: the shipped nominal insertion policy, the robust one (trained with
randomization, ``ROBUST_TRAINING``) and the classical baseline."""
FELT_POLICIES = (
    ("PPO robust (shipped), felt for", "robust"),
    ("PI force law alone, felt for", "zero"),
)
"""The rows added where the hole is not where the robot believes it (randomized): the episode
feels for the mouth first (``task.feel_after=0``, :mod:`peg_in_hole.control.feel`), then the
robust policy inserts, or the PI force law alone with no policy motion."""


def as_made(env: dict[str, Any]) -> dict[str, Any]:
    """A touched-off row's env keys with the touch-off these tables are made with: the robot's
    belief of the hole's position read from the randomizer's shift (none without one), and the
    search's touch-off from 2 mm above the face in 125 ms moves (``robust``'s: 1 mm, 100 ms)."""
    out = dict(env)
    shift = out.get("randomize.hole_shift_mm", (0.0, 0.0))
    for stage in ("", "search.", "insertion."):
        if out.get(stage + "task.touch_off") or out.get(stage + "task.keep_to_offsets"):
            out.setdefault(stage + "task.hole_tolerance_mm", max(abs(v) for v in shift))
    if out.get("search.task.touch_off"):
        out.setdefault("search.task.touch.lift_mm", 2.0)
        out.setdefault("search.task.touch.control.ticks_per_step", 25)
    return out


TOUCHED_AND_TARED = {"task.touch_off": True, "task.feel.tare": True}
"""Table 8's last rows: before the search by feel, the face is touched off (the peg's end then
lies parallel to it, so a polygon rests along its overhanging edge, not on one vertex) and the
sensor is zeroed in free air on the way down (``feel.tare``), so a sensor bias does not move
the centre of pressure the walk reads (docs/robustness.md, "Table 8")."""
TOUCHED_SLOWLY = {
    **TOUCHED_AND_TARED,
    "task.touch.descent_mm": 0.1,
    "task.touch.lift_mm": 0.5,
}
"""The same with a slow touch-off: 0.1 mm a step from 0.5 mm above the face, so the rigid
tool's touches of aluminium peak near 10 N instead of 40 N."""
TOUCHED_CASES = ("triangle, 0.5 mm, aluminium", "triangle, 0.3 mm, nylon")
"""The cases those rows run: the triangles (a 20 mm square's touch-off does not fit the
hole's 30 mm wall beside the mouth, and the squares need none: both meet their targets felt
for as they are)."""


def _case_cells(
    cases: dict[str, dict[str, Any]], randomized: bool, quick: bool
) -> tuple[Cell, ...]:
    groups, trials = (2, 10) if quick else (5, 50)
    extra = randomize_keys() if randomized else {}
    felt = {"task.feel_after": 0}
    rows: list[tuple[str, str, dict[str, Any]]] = [
        (label, policy, {}) for label, policy in POLICIES
    ]
    blocks = [rows]  # then the rows added after the table was made, each block in turn
    if randomized:
        rows += [(label, policy, felt) for label, policy in FELT_POLICIES]
        for how, before in (
            ("touched off and tared", TOUCHED_AND_TARED),
            ("touched off slowly and tared", TOUCHED_SLOWLY),
        ):
            blocks.append(
                [
                    (label.replace(", felt for", f", {how}, felt for"), policy, {**felt, **before})
                    for label, policy in FELT_POLICIES
                ]
            )
    return tuple(
        Cell(
            f"{case}: {label}",
            None,
            policy,
            groups,
            trials,
            task="insertion",
            env=tuple(sorted(as_made({**keys, **extra, **changes}).items())),
        )
        for block in blocks
        for case, keys in cases.items()
        for label, policy, changes in block
        if block is rows or case in TOUCHED_CASES
    )


def _case(shape: str, clearance_mm: float, material: str | None = None) -> dict[str, Any]:
    keys: dict[str, Any] = {"scene.peg.shape": shape, "scene.hole.clearance_mm": clearance_mm}
    if material is not None:
        keys["scene.contact.material"] = material
    return keys


TABLE_8_CASES = {
    "triangle, 0.5 mm, aluminium": _case("triangle", 0.5, "aluminium_6061"),
    "triangle, 0.3 mm, nylon": _case("triangle", 0.3, "nylon"),
    "square, 0.5 mm, aluminium": _case("square", 0.5, "aluminium_6061"),
    "square, 0.3 mm, nylon": _case("square", 0.3, "nylon"),
}
"""Table 8's four configurations, in its order."""
TABLE_10_CASES = {
    "square, 1.0 mm": _case("square", 1.0),
    "triangle, 1.0 mm": _case("triangle", 1.0),
    "cylinder, 0.204 mm": _case("cylinder", 0.204),
    "cylinder, 0.44 mm": _case("cylinder", 0.44),
}
"""Table 10's four configurations (the paper gives no clearance for its square and triangle:
the simulation's nominal 1 mm, §4.2)."""


def table8(quick: bool = False) -> Spec:
    """Paper Table 8: triangle and square pegs at 0.5 mm in aluminium and 0.3 mm in nylon,
    with domain randomization on (the paper ran it on a real robot); each case also felt for
    first (:data:`FELT_POLICIES`), and the triangles touched off and tared before that, at the
    default speed and slowly (:data:`TOUCHED_AND_TARED`, :data:`TOUCHED_SLOWLY`,
    :data:`TOUCHED_CASES`)."""
    return Spec(
        "table8",
        "Paper Table 8 (a real-robot table in the paper; here in simulation with domain "
        "randomization on): shapes, clearances and materials",
        _case_cells(TABLE_8_CASES, randomized=True, quick=quick),
        {f"{case}: PPO (shipped)": TABLE_8[case] for case in TABLE_8_CASES},
    )


TILT_DEG = 10.0
"""Table 9's hole tilt range, degrees (the paper tilts about x only; here about x and y)."""


ACCURATE = {"scene.contact.ccd_tolerance": 1e-10, "search.control.guard.yield_at_halt": True}
"""Table 9's last two rows: the convex collision search run to 1e-10 m (at MuJoCo's 1e-6 it
can end on the wrong side of the peg's flat end, one tick of 75-180 N across the axis), and the
search's target moved onto the tip when a drop halts the motion (the peg falling in is not
pushed on into the bore; docs/robust-skills.md, "Contacts from the wrong side")."""

GENTLE_PRESS = (0.0, 0.0, 15.0, 0.0, 0.0, 0.0)
GENTLE = {
    "scene.hole.edge_radius_mm": 0.8,
    "search.control.force.desired_wrench": GENTLE_PRESS,
    "insertion.control.force.desired_wrench": GENTLE_PRESS,
}
"""Table 9's gentle rows, on top of :data:`ACCURATE`: the edge between the mouth's chamfer and
the top face rounded (a sharp edge gives a peg on a thin crescent of the face a contact through
the chamfer, 45° off the face's normal), and both stages pressing with 15 N instead of the
paper's 25 N (docs/robust-skills.md, "The gentle press and the rim's edge")."""

SOFT_INSERT = (0.0, 0.0, 10.0, 0.0, 0.0, 0.0)
RANDOMIZED = {
    "search.task.zero_sensor": True,
    "insertion.control.force.desired_wrench": SOFT_INSERT,
}
"""Table 9's randomized rows, on top of :data:`ACCURATE` and :data:`GENTLE` and with domain
randomization at its default ranges besides the tilt: the sensor zeroed in free air at each
reset, as a real cell does (``task.zero_sensor``: a bias of 0.5 N across the axis moves the
centre of pressure the search by feel reads by 3 mm), and the insertion pressing with 10 N."""
GUARD_N = 20.0
RANDOMIZED_GUARDED = {**RANDOMIZED, "search.control.guard.lateral_n": GUARD_N}
"""Table 9's guarded rows: :data:`RANDOMIZED` with the search's moves stopped once the force
across the tool axis passes 20 N instead of 30 N (the guarded move of
:class:`~peg_in_hole.control.safety.GuardConfig`)."""
ORIGIN = {"insertion.task.handoff_axis_n": 1.0, "insertion.task.recentre_depth_mm": 1.5}
RANDOMIZED_ORIGIN = {**RANDOMIZED_GUARDED, **ORIGIN}
"""Table 9's origin rows: :data:`RANDOMIZED_GUARDED` with the insertion counting its lateral
position from the axis the chamfer's push points to at the hand-off (where it pushes with 1 N
or more, over three times the sensor noise's largest deviation) instead of from the tip, and
from where the tip is once it is 1.5 mm down (past the 1 mm chamfer, in the bore). Counted from
the tip, the PPO insertion steers for a point up to 1 mm off the axis, in the wall
(docs/robust-skills.md, "The hand-off origin")."""
RANDOMIZED_KEPT = {**RANDOMIZED_ORIGIN, "search.task.keep_to_offsets": True}
"""Table 9's last two rows: :data:`RANDOMIZED_ORIGIN` with the search's moves clipped to the
box round its start that holds the hole (``search.task.keep_to_offsets``): a policy misled by
its views at the steepest tilts stops at the box's edge instead of leaving the search range
before the walk by feel is due (docs/robust-skills.md, "The kept box")."""


def table9(quick: bool = False) -> Spec:
    """Paper Table 9: the whole assembly with the hole tilted uniformly within ±10° about
    both horizontal axes, unknown to the robot: the shipped policies after a touch-off (the
    hole's axis measured on its face), the same with the search's views rectified onto the
    measured face (``search.task.view_rectification``), the same going on by feel after four
    steps of the policy without a drop (``search.task.feel_after``), the same without a
    touch-off, and the classical pipeline (spiral search, 200 steps, then adaptive impedance)
    after the same touch-off; then the felt-for row and the classical one again with
    :data:`ACCURATE` contacts, both once more with the :data:`GENTLE` rim and press (the
    felt-for one inserting by the PI force law alone), and both again with domain
    randomization on (:data:`RANDOMIZED`: the sensor zeroed, the PPO insertion at 10 N), and
    both with the search's guarded move at 20 N (:data:`RANDOMIZED_GUARDED`), and both with the
    insertion's lateral origin read off the chamfer (:data:`RANDOMIZED_ORIGIN`), and both with
    the search kept to the box that holds the hole (:data:`RANDOMIZED_KEPT`)."""
    groups, trials = (2, 10) if quick else (5, 50)
    tilt = {"randomize.hole_tilt_deg": (-TILT_DEG, TILT_DEG)}
    touch = {"search.task.touch_off": True}
    unet = {"search.task.masks": "unet"}
    rectified = {**unet, **tilt, **touch, "search.task.view_rectification": True}
    felt = {**rectified, "search.task.feel_after": 4}
    classical = {**tilt, **touch, "search.task.max_steps": 200}
    felt_label = "PPO (shipped), touch-off, views rectified, felt for after 4 steps"
    classical_label = "Spiral search + adaptive impedance, touch-off"
    accurate = ", contacts to 1e-10 m, yield at the halt"
    gentle = ", rim edge rounded, pressed at 15 N"
    randomized = ", domain randomization on, sensor zeroed"
    guarded = f", the search guarded at {GUARD_N:g} N"
    origin = ", the insertion's origin read off the chamfer and again in the bore"
    kept = ", the search kept to its start's offsets"
    randomized_rows = (  # each ours, then the classical pipeline, randomized
        ("", RANDOMIZED),
        (guarded, RANDOMIZED_GUARDED),
        (guarded + origin, RANDOMIZED_ORIGIN),
        (guarded + origin + kept, RANDOMIZED_KEPT),
    )
    rows: tuple[tuple[str, str, dict[str, Any]], ...] = (
        ("PPO (shipped), touch-off", "bundled", {**unet, **tilt, **touch}),
        ("PPO (shipped), touch-off, views rectified", "bundled", rectified),
        (felt_label, "bundled", felt),
        ("PPO (shipped), no touch-off", "bundled", {**unet, **tilt}),
        (classical_label, "spiral+impedance", classical),
        (felt_label + accurate, "bundled", {**felt, **ACCURATE}),
        (classical_label + accurate, "spiral+impedance", {**classical, **ACCURATE}),
        (
            "PPO search (shipped) + PI force law alone, touch-off, views rectified, felt for "
            "after 4 steps" + accurate + gentle,
            "bundled+zero",
            {**felt, **ACCURATE, **GENTLE},
        ),
        (
            classical_label + accurate + gentle,
            "spiral+impedance",
            {**classical, **ACCURATE, **GENTLE},
        ),
        *(
            row
            for more, keys in randomized_rows
            for row in (
                (
                    felt_label + accurate + gentle + randomized + ", inserting at 10 N" + more,
                    "bundled",
                    {**randomize_keys(), **felt, **ACCURATE, **GENTLE, **keys},
                ),
                (
                    classical_label + accurate + gentle + randomized + more,
                    "spiral+impedance",
                    {**randomize_keys(), **classical, **ACCURATE, **GENTLE, **keys},
                ),
            )
        ),
    )
    cells = tuple(
        Cell(
            label,
            None,
            policy,
            groups,
            trials,
            task="assembly",
            env=tuple(sorted(as_made(keys).items())),
        )
        for label, policy, keys in rows
    )
    return Spec(
        "table9",
        f"Paper Table 9: the whole assembly under a random hole tilt (±{TILT_DEG:g}° about x "
        "and y, unknown to the robot)",
        cells,
        {"PPO (shipped), touch-off": TABLE_9["insertion_success"][-1]},
        stage_paper=("Table 9", TABLE_9),
    )


def table10(quick: bool = False) -> Spec:
    """Paper Table 10: square and triangle pegs, and the cylinder at 0.204 and 0.44 mm."""
    return Spec(
        "table10",
        "Paper Table 10: shapes and clearances (simulation, nominal physics)",
        _case_cells(TABLE_10_CASES, randomized=False, quick=quick),
        {f"{case}: PPO (shipped)": TABLE_10[case] for case in TABLE_10_CASES},
    )


__all__ = [
    "ACCURATE",
    "FELT_POLICIES",
    "GENTLE",
    "ORIGIN",
    "RANDOMIZED",
    "RANDOMIZED_GUARDED",
    "RANDOMIZED_KEPT",
    "RANDOMIZED_ORIGIN",
    "ROBUST_TRAINING",
    "TABLE_8_CASES",
    "TABLE_10_CASES",
    "TILT_DEG",
    "TOUCHED_AND_TARED",
    "TOUCHED_CASES",
    "TOUCHED_SLOWLY",
    "as_made",
    "table8",
    "table9",
    "table10",
]
