"""The insertion stage's configuration: its MDP and what its env is built from (§3.2.3, §4.3)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from peg_in_hole.control import ControlConfig, ForceControlConfig
from peg_in_hole.control.feel import FeelConfig
from peg_in_hole.control.safety import refuse_search_only
from peg_in_hole.control.touchoff import TouchOffConfig
from peg_in_hole.envs.features import FeatureMap
from peg_in_hole.rewards import InsertionReward, InsertionRewardConfig
from peg_in_hole.rewards.terms import check_step_limit
from peg_in_hole.sim import SceneConfig
from peg_in_hole.sim.randomize import PhysicsRandomizationConfig
from peg_in_hole.sim.scene_config import ToolConfig
from peg_in_hole.systems import SOFT_INSERT, YIELDING_KI

OBS_NAMES = ("p_x", "p_y", "p_z", "o_x", "o_y", "o_z", "F_x", "F_y", "F_z", "M_x", "M_y", "M_z")
"""The 12 observation entries (Eq. 23), in order."""


@dataclass(frozen=True)
class InsertionTaskConfig:
    """The insertion MDP: start, end, action scale and observation bounds."""

    offset_mm: float = 1.0
    """Start offset of the tip from the hole axis, uniform in (−offset, +offset) on x and y, mm."""
    start_height_mm: float = 1.0
    """Start height of the tip above the mouth, mm."""
    success_depth_mm: float = 10.0
    """Depth of the tip below the mouth that counts as success, mm."""
    max_steps: int = 30
    """Step limit k_in^m; the env truncates there."""
    max_translation_mm: float = 0.8
    """Largest translation of one action on each axis, mm (paper: Δz ≤ 0.8 mm)."""
    max_rotation_deg: float = 0.5
    """Largest rotation of one action about each axis, degrees."""
    obs_low: tuple[float, ...] = (
        -3.0,
        -3.0,
        -12.0,
        -5.0,
        -5.0,
        -5.0,
        -50.0,
        -50.0,
        -20.0,
        -2.0,
        -2.0,
        -2.0,
    )
    """Lower normalization bounds of the observation (Eq. 25): mm, deg, N, N·m."""
    obs_high: tuple[float, ...] = (3.0, 3.0, 3.0, 5.0, 5.0, 5.0, 50.0, 50.0, 80.0, 2.0, 2.0, 2.0)
    """Upper normalization bounds of the observation (Eq. 25): mm, deg, N, N·m."""
    end_on_force_limit: bool = True
    """End the episode as a failure when |F| or |M| passes the control layer's safety limit."""
    touch_off: bool = False
    """Measure the hole's axis before each episode (:mod:`peg_in_hole.control.touchoff`:
    three guarded touches of the top face around the mouth) and insert along it: the
    observation, the actions and the start pose then count in the measured frame. For a hole
    whose tilt is not known (``randomize.hole_tilt_deg``); its time counts in the episode's."""
    hole_tolerance_mm: float = 0.3
    """How far the robot believes the hole may lie from its nominal position, on x and on y,
    ±mm (the cell's position tolerance; the world's error, ``randomize.hole_shift_mm``, is
    never read): the touch-off's points keep clear of a mouth anywhere within it."""
    touch: TouchOffConfig = field(default_factory=TouchOffConfig)
    """How the touch-off touches (with ``touch_off``): the rigid tool's 0.5 mm a step from 2 mm
    above the face. A rigid tool meets the face harder the faster it comes: 0.5 mm a step gave
    touches of 41 N p95 on aluminium, 0.1 mm about 10 N (``touch.descent_mm``), and with a slow
    descent a lower start (``touch.lift_mm``) keeps the touch-off short."""
    zero_sensor: bool = True
    """Zero the F/T sensor at each reset, the peg held still in free air above the face,
    before anything touches it (a real cell's ``zeroFtSensor``; :meth:`~peg_in_hole.envs.
    base.MujocoTaskEnv.zero_sensor_at_start`): a randomized bias (``randomize.ft_force_bias_n``,
    ``ft_torque_bias_nm``) is then left only as the noise of the readings it was taken from.
    Its time counts in the episode's. The paper: off (False); a stage that takes over from a
    search zeroes nothing (off there)."""
    feel_after: int | None = 0
    """The walk by feel's trigger (the search's too); here None (never) or 0: feel for the mouth
    before the first step (:mod:`peg_in_hole.control.feel`), lower the peg onto the believed axis
    and step it towards the hole along the moments it reads till it drops in; the episode starts
    there, its lateral position counted from where the peg entered. For a hole not quite where
    the robot believes it (``randomize.hole_shift_mm``); its time and peaks count in the episode.
    The paper: None."""
    handoff_feel_after: int | None = 2
    """After a search's hand-off (:meth:`InsertionEnv.take_over`), a peg not yet past the entry
    (``bore_depth_mm``) after this many steps walks by feel from where it is, in the chamfer,
    till it drops in (a polygon the chamfer holds by its edges), and counts its lateral position
    from there; its time and peaks count in that step's. None: never (the paper)."""
    feel: FeelConfig = field(default_factory=FeelConfig)
    """How the mouth is felt for (with ``feel_after`` or ``handoff_feel_after``)."""
    handoff_axis_n: float = 1.0
    """Taking over from a search (:meth:`InsertionEnv.take_over`), count the lateral position
    from the axis the chamfer's push points to (:func:`~peg_in_hole.control.feel.
    axis_from_chamfer`, the hole's clearance and chamfer as designed) where that push is at least
    this many newtons, N; 0: from the tip, where the search left it (the paper)."""
    recentre_depth_mm: float = 1.5
    """Once the tip is this far below the mouth's plane (past the chamfer, in the bore), count
    the lateral position from where it is then, mm; 0: never (the paper). In the bore the axis lies within
    the clearance of the tip, so the origin the policy steers to can be reached; counted from a
    search's hand-off in the chamfer, up to 1 mm off the axis, it lies in the wall."""
    bore_depth_mm: float = 1.5
    """Once the tip is this far below the mouth's plane (measured, as the recentring reads it:
    past the entry, where a tight polygon wedges if pushed fast), the force law along the axis
    runs with ``bore_axial``'s gain and rate, so the peg goes down the bore as fast as the law
    lets it rather than at the paper's 5 mm/s; 0: never (the paper)."""
    bore_axial: tuple[float, float] = (2e-3, 1e-4)
    """In the bore (``bore_depth_mm``), the force law's K_i along the axis, m/(N·s), and the
    largest change of its displacement in one tick, m (the paper's: 4e-4 and 2.5e-5)."""

    def feature_map(self) -> FeatureMap:
        """Eq. 25 on the raw observation (all 12 entries)."""
        return FeatureMap(self.obs_low, self.obs_high)

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        names = ("offset_mm", "start_height_mm", "max_translation_mm", "max_rotation_deg")
        more = ("recentre_depth_mm", "bore_depth_mm", "handoff_axis_n", "hole_tolerance_mm")
        for name in (*names, *more):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"task.{name} must be a finite number >= 0, got {value!r}")
        if not (math.isfinite(self.success_depth_mm) and self.success_depth_mm > 0):
            raise ValueError(f"task.success_depth_mm must be > 0, got {self.success_depth_mm!r}")
        gain = self.bore_axial
        if len(gain) != 2 or not all(math.isfinite(v) and v > 0 for v in gain):
            raise ValueError(f"task.bore_axial must be two finite numbers > 0, got {gain!r}")
        if not isinstance(self.max_steps, int) or self.max_steps < 1:
            raise ValueError(f"task.max_steps must be an integer >= 1, got {self.max_steps!r}")
        try:
            self.touch.validate()
        except ValueError as err:  # TouchOffConfig names its fields touch_off.*
            raise ValueError(f"task.touch.{str(err).removeprefix('touch_off.')}") from None
        if self.feel_after is not None and (type(self.feel_after) is not int or self.feel_after):
            raise ValueError(f"task.feel_after must be null or 0 here, got {self.feel_after!r}")
        walk = self.handoff_feel_after
        if walk is not None and (type(walk) is not int or walk < 1 or not self.bore_depth_mm):
            raise ValueError(
                "task.handoff_feel_after must be null or an integer >= 1, with task.bore_depth_mm "
                f"> 0 (the depth past the entry), got {walk!r}"
            )
        self.feel.validate()
        if len(self.obs_low) != 12 or len(self.obs_high) != 12:
            raise ValueError("task.obs_low and task.obs_high must have 12 values each")
        if any(h <= lo for lo, h in zip(self.obs_low, self.obs_high, strict=True)):
            raise ValueError("task.obs_high must exceed task.obs_low on every entry")


def insertion_scene() -> SceneConfig:
    """The insertion task's scene: the paper's sharp-rimmed hole, the peg on the tool float the
    search uses (20 kN/m along the tool axis; in the whole assembly the insertion shares the
    search's scene). On a rigid tool a tight bore jams: at 0.1 mm of clearance, randomized,
    the peak force's p95 is about 100 N against about 20-40 N on the float."""
    return SceneConfig(tool=ToolConfig(stiffness_n_per_m=20_000.0))


def insertion_control() -> ControlConfig:
    """The insertion's control layer: the 6-axis PI force law pressing 10 N along the axis (the
    paper 25 N) and yielding across it four times as fast as the paper's law (K_i 8e-4 against
    2e-4 m/(N·s)): the policy's push into the bore's wall, 0.8 mm a step, is met at about 10 N
    instead of 40 N."""
    return ControlConfig(force=ForceControlConfig(desired_wrench=SOFT_INSERT, ki=YIELDING_KI))


def handoff_task() -> InsertionTaskConfig:
    """The insertion's MDP as a stage that takes over from a search: it zeroes no sensor (the
    search did, before anything touched)."""
    return InsertionTaskConfig(zero_sensor=False)


@dataclass(frozen=True)
class InsertionEnvConfig:
    """Everything ``PegInHole-Insertion-v0`` is built from."""

    scene: SceneConfig = field(default_factory=insertion_scene)
    """Robot, peg, hole, contact model, tool."""
    control: ControlConfig = field(default_factory=insertion_control)
    """Force law, interpolation, sensor, safety."""
    reward: InsertionRewardConfig = field(default_factory=InsertionRewardConfig)
    """The reward; its depth domain and step limit follow the task."""
    task: InsertionTaskConfig = field(default_factory=InsertionTaskConfig)
    """Start, end, action and observation of the MDP."""
    randomize: PhysicsRandomizationConfig = field(default_factory=PhysicsRandomizationConfig)
    """Per-episode physics and sensing ranges (domain randomization; all off by default,
    ``--randomize`` turns on :data:`~peg_in_hole.sim.randomize.DEFAULT_RANDOMIZATION`)."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range (no model built)."""
        self.scene.validate()
        self.control.validate()
        self.task.validate()
        refuse_search_only(self.control.guard)
        if self.scene.hole.depth_mm < self.task.success_depth_mm:
            raise ValueError(
                f"scene.hole.depth_mm ({self.scene.hole.depth_mm}) must be at least "
                f"task.success_depth_mm ({self.task.success_depth_mm})"
            )
        check_step_limit(
            self.reward.max_steps, self.task.max_steps, InsertionRewardConfig().max_steps
        )
        InsertionReward(self.task_reward())
        self.randomize.validate()

    def task_reward(self) -> InsertionRewardConfig:
        """The reward as the env runs it: the task's step limit and success depth."""
        return replace(self.reward, max_steps=self.task.max_steps).with_success_depth(
            self.task.success_depth_mm
        )
