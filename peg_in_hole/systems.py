"""Systems: the method as one named object (DESIGN.md, "Systems and scenarios").

A :class:`System` is the ordered recipe of skills the robot runs, each a :class:`Skill` with the
settings that put it in a task's MDP. Two ship:

- ``robust`` (the default): the sensor zeroed in free air, the hole's face touched off and the
  views rectified onto it, the learned search kept to the box that holds the hole, with a
  guarded move and a gentle press, going on by feel when the views do not find the mouth, the
  hand-off counting from the axis the chamfer points to (and a peg still at the entry walking
  by feel into the bore), the learned insertion recentred in
  the bore pressing 10 N, yielding across its axis and lowered fast once past the entry, and
  contacts solved to 1e-10 m;
- ``paper``: the paper's nominal method (the learned search on the U-Net's masks handing over
  to the learned insertion at 25 N), which reproduces Tables 4, 5, 6 and 11.

Each skill's settings are the configs' defaults, so a config built with no keys runs
``robust``; each skill also names its settings without it (``Skill.off``, the paper's), and a
system sets those for every skill it lacks: ``paper`` lacks them all.

A system is method, never scenario: the part, the fit, the material, the tilt, the
randomization and the camera realism are the conditions a system is evaluated under, set apart
from it (``--randomize``, ``--tilt-range``, ``--set scene.…``). A skill's settings are dotted
keys of one stage's config (``search``, ``insertion``) or of the shared scene; :meth:`System.keys`
places them in a task's config: under ``search.`` and ``insertion.`` in the whole assembly,
bare in the stage's own task.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

STAGES = ("search", "insertion", "first", "scene", "insertion_scene")
"""Where a skill's settings live: one stage's config, the stage that begins the episode
(``first``: what happens at its reset), the scene both stages share, or the insertion task's
own scene (``insertion_scene``: in the whole assembly the insertion runs on the search's)."""

TASK_STAGES: dict[str, dict[str, str]] = {
    "assembly": {"search": "search.", "insertion": "insertion.", "first": "search.", "scene": ""},
    "assembly-insertion": {
        "search": "search.",
        "insertion": "insertion.",
        "first": "search.",
        "scene": "",
    },
    "search": {"search": "", "first": "", "scene": ""},
    "insertion": {"insertion": "", "first": "", "scene": "", "insertion_scene": ""},
}
"""Each task's stages and the prefix of their keys in its config (a stage a task lacks is left
out of it)."""


@dataclass(frozen=True)
class Skill:
    """One step of the method: what it does, and the settings that switch it on."""

    name: str
    """Short name (``touch_off``)."""
    summary: str
    """What the robot does with it, in a line."""
    stage: str
    """Whose config holds its settings: ``search``, ``insertion``, ``first`` or ``scene``."""
    keys: Mapping[str, Any]
    """Its settings, dotted keys of the stage's config (the config's defaults)."""
    off: Mapping[str, Any]
    """The same keys without the skill: the paper's method."""

    def keys_in(self, task: str, on: bool = True) -> dict[str, Any]:
        """Its settings (``on``) or the paper's values of them as dotted keys of ``task``'s
        config (none where the task lacks its stage)."""
        if task not in TASK_STAGES:
            raise ValueError(f"task must be one of {sorted(TASK_STAGES)}, got {task!r}")
        prefix = TASK_STAGES[task].get(self.stage)
        keys = self.keys if on else self.off
        return {} if prefix is None else {prefix + k: v for k, v in keys.items()}

    def __post_init__(self) -> None:
        if self.stage not in STAGES:
            raise ValueError(
                f"skill {self.name}: stage must be one of {STAGES}, got {self.stage!r}"
            )
        if set(self.keys) != set(self.off):
            raise ValueError(f"skill {self.name}: keys and off must set the same keys")


@dataclass(frozen=True)
class System:
    """The method as one object: its skills in the order the robot runs them."""

    name: str
    summary: str
    skills: tuple[Skill, ...] = ()
    policies: Mapping[str, str] = field(default_factory=dict)
    """The shipped policy ``bundled`` stands for in a task under this system: task name →
    one of that task's shipped names (a task left out: its own shipped policy)."""

    def keys(self, task: str) -> dict[str, Any]:
        """The dotted keys of ``task``'s config that make it this system's method: every
        skill's settings, on where the system has the skill, the paper's values where not."""
        if task not in TASK_STAGES:
            raise ValueError(f"task must be one of {sorted(TASK_STAGES)}, got {task!r}")
        mine = {skill.name for skill in self.skills}
        out: dict[str, Any] = {}
        for skill in ROBUST_SKILLS:
            out.update(skill.keys_in(task, on=skill.name in mine))
        return out

    def skill(self, name: str) -> Skill:
        """The skill called ``name``; a name the system lacks is refused with its skills."""
        for skill in self.skills:
            if skill.name == name:
                return skill
        names = [s.name for s in self.skills]
        raise ValueError(f"system {self.name!r} has no skill {name!r}; its skills: {names}")


PAPER_PRESS = (0.0, 0.0, 25.0, 0.0, 0.0, 0.0)
"""The desired wrench of both stages in the paper (§4.3): 25 N along the tool axis."""
PAPER_KI = (2e-4, 2e-4, 4e-4, 0.02, 0.02, 0.02)
"""The PI force law's integral gains in the paper: m/(N·s) on forces, rad/(N·m·s) on torques."""
GENTLE_PRESS = (0.0, 0.0, 15.0, 0.0, 0.0, 0.0)
"""The search's desired wrench in ``robust``: N, N·m, tool frame (the paper presses 25 N)."""
SOFT_INSERT = (0.0, 0.0, 10.0, 0.0, 0.0, 0.0)
"""The insertion's desired wrench in ``robust``."""
YIELDING_KI = (8e-4, 8e-4, 4e-4, 0.02, 0.02, 0.02)
"""The insertion's PI gains in ``robust``: across the axis four times the paper's (2e-4
m/(N·s)), so the force law backs the peg off a wall the policy pushes it into faster than the
push comes (0.8 mm a step, 32 µm a tick, met at about 10 N instead of 40 N)."""

ROBUST_SKILLS = (
    Skill(
        "tool_float",
        "the insertion runs on the tool float the search uses (20 kN/m along the tool axis), "
        "as it does in the whole assembly, rather than on a rigid tool that jams a tight bore",
        "insertion_scene",
        {"scene.tool.stiffness_n_per_m": 20_000.0},
        {"scene.tool.stiffness_n_per_m": 0.0},
    ),
    Skill(
        "accurate_contacts",
        "contacts solved to 1e-10 m, so none ends on the wrong side of the peg's flat end",
        "scene",
        {"scene.contact.ccd_tolerance": 1e-10},
        {"scene.contact.ccd_tolerance": 1e-6},
    ),
    Skill(
        "zero_sensor",
        "the F/T sensor tared in free air at each reset, as a real cell does",
        "first",
        {"task.zero_sensor": True},
        {"task.zero_sensor": False},
    ),
    Skill(
        "touch_off",
        "the hole's face touched at three points before the search: its measured axis",
        "search",
        {"task.touch_off": True},
        {"task.touch_off": False},
    ),
    Skill(
        "rectify",
        "both camera views rectified onto the measured face before segmentation",
        "search",
        {"task.view_rectification": True},
        {"task.view_rectification": False},
    ),
    Skill(
        "gentle_press",
        "the search presses 15 N on the face, with a guarded move that stops at 20 N across the "
        "axis, and its target moved onto the tip when a drop halts the motion",
        "search",
        {
            "control.force.desired_wrench": GENTLE_PRESS,
            "control.guard.lateral_n": 20.0,
            "control.guard.yield_at_halt": True,
        },
        {
            "control.force.desired_wrench": PAPER_PRESS,
            "control.guard.lateral_n": 30.0,
            "control.guard.yield_at_halt": False,
        },
    ),
    Skill(
        "kept_box",
        "each search move clipped to the box round the start that holds the hole",
        "search",
        {"task.keep_to_offsets": True},
        {"task.keep_to_offsets": False},
    ),
    Skill(
        "feel_walk",
        "after 4 steps of the learned search without a drop, the search goes on by feel "
        "(towards the centre of pressure the mouth's chamfer gives)",
        "search",
        {"task.feel_after": 4},
        {"task.feel_after": None},
    ),
    Skill(
        "feel_entry",
        "an insertion that begins the episode (no search before it) first walks by feel into "
        "the mouth, and inserts from where the peg entered (after a hand-off the search has "
        "found it)",
        "insertion",
        {"task.feel_after": 0},
        {"task.feel_after": None},
    ),
    Skill(
        "handoff_origin",
        "at the hand-off the insertion counts its lateral position from the axis the chamfer's "
        "push points to, and from the tip again once it is 1.5 mm in the bore",
        "insertion",
        {"task.handoff_axis_n": 1.0, "task.recentre_depth_mm": 1.5},
        {"task.handoff_axis_n": 0.0, "task.recentre_depth_mm": 0.0},
    ),
    Skill(
        "soft_insert",
        "the learned insertion presses 10 N instead of 25 N",
        "insertion",
        {"control.force.desired_wrench": SOFT_INSERT},
        {"control.force.desired_wrench": PAPER_PRESS},
    ),
    Skill(
        "entry_walk",
        "after a hand-off, a peg still at the entry 2 steps on walks by feel from where it is "
        "until it drops in (a polygon the chamfer holds by its edges)",
        "insertion",
        {"task.handoff_feel_after": 2},
        {"task.handoff_feel_after": None},
    ),
    Skill(
        "fast_bore",
        "past the entry (1.5 mm into the bore) the insertion's force law along the axis runs "
        "with five times the paper's gain, so the insertion takes about half the steps",
        "insertion",
        {"task.bore_depth_mm": 1.5},
        {"task.bore_depth_mm": 0.0},
    ),
    Skill(
        "yielding_insert",
        "the insertion's force law yields across the axis four times as fast as the paper's, "
        "so a push into the bore's wall is met with a quarter of the force",
        "insertion",
        {"control.force.ki": YIELDING_KI},
        {"control.force.ki": PAPER_KI},
    ),
)
"""Every skill a system may have, in the order they act: ``robust`` has them all (besides the
learned search and insertion), ``paper`` none."""

SYSTEMS: dict[str, System] = {
    "robust": System(
        "robust",
        "touch-off, sensor zero, rectified views, the learned search kept to its box and "
        "walking by feel, the hand-off origin off the chamfer, the learned insertion at 10 N "
        "yielding across its axis and quick down the bore",
        ROBUST_SKILLS,
        # one policy per stage, each trained under robust across shapes, fits and materials
        policies={
            "search": "conditions",
            "insertion": "conditions",
            "assembly-insertion": "conditions",
        },
    ),
    "paper": System(
        "paper",
        "the paper's nominal method: the learned search hands over to the learned insertion",
    ),
}
"""Every system by name."""

DEFAULT_SYSTEM = "robust"
"""What ``evaluate``, ``demo`` and ``run`` run unless ``--system`` says otherwise."""


def system(name: str) -> System:
    """The system called ``name``; another name is refused with the valid ones."""
    if name not in SYSTEMS:
        raise ValueError(f"--system must be one of {sorted(SYSTEMS)}, got {name!r}")
    return SYSTEMS[name]


__all__ = ["DEFAULT_SYSTEM", "ROBUST_SKILLS", "SYSTEMS", "Skill", "System", "system"]
