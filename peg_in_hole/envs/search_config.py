"""The search stage's configuration: its MDP, its scene and its control layer (§3.2.2, §4.1)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from peg_in_hole.control import ControlConfig, ForceControlConfig
from peg_in_hole.control.contact_state import ContactStateConfig
from peg_in_hole.control.feel import FeelConfig
from peg_in_hole.control.safety import GuardConfig, LimitsConfig
from peg_in_hole.control.touchoff import TouchOffConfig
from peg_in_hole.envs.features import FeatureMap
from peg_in_hole.rewards import SearchReward, SearchRewardConfig
from peg_in_hole.rewards.terms import check_step_limit
from peg_in_hole.sim import CameraConfig, HoleConfig, SceneConfig
from peg_in_hole.sim.randomize import PhysicsRandomizationConfig
from peg_in_hole.sim.scene import ToolConfig
from peg_in_hole.systems import GENTLE_PRESS

OBS_MODES = ("tri-modal", "force-position", "position", "force")
"""Observation modes: images + force + position (the method), and the ablations of Table 11."""
MASK_SOURCES = ("ground-truth", "unet")
"""Where the tri-modal masks come from: the simulator's segmentation render, or the U-Net on
the rendered RGB frames (what a real cell would have)."""
FEATURE_NAMES = ("p_x", "p_y", "p_z", "o_x", "o_y", "o_z", "F_x", "F_y", "F_z", "M_x", "M_y", "M_z")
"""The 12 pose and F/T features (Eq. 22), in order."""
_MODE_FEATURES = {
    "tri-modal": slice(0, 12),
    "force-position": slice(0, 12),
    "position": slice(0, 6),
    "force": slice(6, 12),
}


def search_feel() -> FeelConfig:
    """The search by feel of ``task.feel_after``: first steps of 2 mm (a peg that stands
    millimetres off the mouth), halved at each reversal down to 0.1 mm, 30 steps at most
    (3.75 s)."""
    return FeelConfig(first_step_mm=2.0, max_steps=30)


FLOAT_TOUCH = TouchOffConfig(
    descent_mm=4.0,
    lift_mm=1.0,
    control=ControlConfig(ticks_per_step=20, force=ForceControlConfig(ki=(0.0,) * 6)),
)
"""The search's touch-off, on the tool float: descents at 4 mm a policy step (eight times the
rigid tool's: the float takes the impact, peaks of about 14 N against 70 N for a rigid tool at
1 mm) from 1 mm above the face, and moves between the points of 20 ticks (100 ms)."""


@dataclass(frozen=True)
class SearchTaskConfig:
    """The search MDP: start, end, action scale, observation."""

    offset_x_mm: float = 20.0
    """Start offset of the peg from the hole on x, uniform in (−offset, +offset), mm (Table 1)."""
    offset_y_mm: float = 5.0
    """Start offset on y, mm (Table 1)."""
    range_x_mm: float = 25.0
    """Search range on x: |d_x| beyond it ends the episode as a failure, mm."""
    range_y_mm: float = 10.0
    """Search range on y, mm."""
    max_steps: int = 20
    """Step limit k_se^m; the env truncates there."""
    max_translation_mm: float = 10.0
    """Largest translation of one action on x and on y, mm."""
    start_gap_mm: float = 0.3
    """Height of the tip above the top face before it is pressed on, mm."""
    settle_steps: int = 3
    """Policy steps of pressing on (zero action) before the episode starts."""
    observation: str = "tri-modal"
    """One of OBS_MODES."""
    masks: str = "ground-truth"
    """One of MASK_SOURCES."""
    unet_weights: str = ""
    """U-Net weights for ``masks="unet"``; empty: the shipped weights."""
    zero_sensor: bool = True
    """Zero the F/T sensor at each reset, the peg held still in free air above the face,
    before anything touches it (a real cell's ``zeroFtSensor``; :meth:`~peg_in_hole.envs.
    base.MujocoTaskEnv.zero_sensor_at_start`): a randomized bias (``randomize.ft_force_bias_n``,
    ``ft_torque_bias_nm``) is then left only as the noise of the readings it was taken from.
    Its time counts in the episode's. The paper: off."""
    touch_off: bool = True
    """Measure the hole's axis at each reset (three guarded touches of the top face,
    :mod:`peg_in_hole.control.touchoff`) and search in the measured face plane with the tool
    along the measured axis: the way to a hole whose tilt is not known
    (``randomize.hole_tilt_deg``). Its time counts in the episode's. The paper: off."""
    touch: TouchOffConfig = field(default_factory=lambda: FLOAT_TOUCH)
    """How the touch-off touches (with ``touch_off``): :data:`FLOAT_TOUCH`."""
    touch_off_from_truth: bool = False
    """With ``touch_off``: skip the three touches and take the simulator's true axis as the
    measured one (the touch-off measures it within 0.06°), the moves to the start made all
    the same: a training shortcut at a fraction of the touch-off's simulated time. Never for
    an evaluation."""
    camera_realism: bool = False
    """The cameras see like real ones (:data:`peg_in_hole.vision.realism.REALISTIC`: noise,
    blur, exposure, colour balance, pose errors drawn per episode) before the U-Net, which is
    then the one trained on such frames (``policies/unet_realism``) unless ``unet_weights``
    names another."""
    camera_registration: bool = False
    """At each reset, register each camera's view on the peg (:mod:`peg_in_hole.vision.
    registration`): where a calibrated camera would show the peg at its known pose against
    where the camera shows it gives the view's offset, and the episode's masks are moved back
    by it (a camera mounted off its calibration, ``camera_realism``)."""
    view_rectification: bool = True
    """With ``touch_off``: show the policy each camera's view as it would be of the hole turned
    level (:mod:`peg_in_hole.vision.rectify`): the masks are mapped through the homography of
    the measured face plane between the camera and the camera turned with the measured tilt,
    so the mouth appears where the policy learned to look for it. The paper: off."""
    feel_after: int | None = 4
    """The walk by feel's trigger, the insertion's too: after this many steps of the policy
    without a drop, the search goes on by feel (:class:`~peg_in_hole.control.feel.FeelSearch`
    from where the peg is, in the episode's hole frame): the centre of pressure of the
    crescent the peg rests on points away from the mouth. The step ends the episode, a success
    if the peg dropped in; None: never (the paper). The search walks after at least one step (0, before
    the first, is the insertion's)."""
    feel: FeelConfig = field(default_factory=search_feel)
    """How the search by feel walks (with ``feel_after``)."""
    hole_tolerance_mm: float = 0.3
    """How far the robot believes the hole may lie from its nominal position, on x and on y,
    ±mm: the cell's position tolerance (0.3, ``--randomize``'s range of the world's error,
    ``randomize.hole_shift_mm``, which the robot never reads). The touch-off's points keep
    clear of a mouth anywhere within it, and ``keep_to_offsets``' box holds it."""
    keep_to_offsets: bool = True
    """Clip each of the policy's moves so that the peg stays within the start's offsets of
    where it started (``offset_x_mm`` on x, ``offset_y_mm`` on y, plus ``hole_tolerance_mm``;
    in the episode's hole frame): the hole lies in that box, and clipping a point onto a box
    that holds the hole never takes it farther from the hole. A policy that walks away,
    misled by its views, then stops at the box's edge instead of leaving the search range
    (docs/robust-skills.md, "The kept box"). The paper: off."""
    in_mouth_mm: float = 0.3
    """Ground truth of "dropped in": the tip this far below the mouth plane, mm (scores the
    detector; never used by the episode's end)."""
    obs_low: tuple[float, ...] = (
        -30.0,
        -15.0,
        -5.0,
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
    """Lower normalization bounds of the 12 features (Eq. 25): mm, deg, N, N·m."""
    obs_high: tuple[float, ...] = (30.0, 15.0, 5.0, 5.0, 5.0, 5.0, 50.0, 50.0, 80.0, 2.0, 2.0, 2.0)
    """Upper normalization bounds of the 12 features."""

    def feature_map(self) -> FeatureMap:
        """Eq. 25 on the raw observation, and the entries this observation mode keeps."""
        keep = _MODE_FEATURES[self.observation]
        return FeatureMap(self.obs_low, self.obs_high, (keep.start, keep.stop))

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        names = ("offset_x_mm", "offset_y_mm", "start_gap_mm", "in_mouth_mm", "hole_tolerance_mm")
        for name in names:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"task.{name} must be a finite number >= 0, got {value!r}")
        for name in ("range_x_mm", "range_y_mm", "max_translation_mm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"task.{name} must be a finite number > 0, got {value!r}")
        if self.offset_x_mm >= self.range_x_mm or self.offset_y_mm >= self.range_y_mm:
            raise ValueError("task.offset_x_mm and offset_y_mm must be inside the search range")
        for name in ("max_steps", "settle_steps"):
            value, least = getattr(self, name), 1 if name == "max_steps" else 0
            if not isinstance(value, int) or value < least:
                raise ValueError(f"task.{name} must be an integer >= {least}, got {value!r}")
        try:
            self.touch.validate()
        except ValueError as err:  # TouchOffConfig names its fields touch_off.*
            raise ValueError(f"task.touch.{str(err).removeprefix('touch_off.')}") from None
        walk = self.feel_after
        if walk is not None and (not isinstance(walk, int) or isinstance(walk, bool) or walk < 1):
            raise ValueError(
                "task.feel_after must be null (never) or an integer >= 1 (the search walks "
                f"after its policy's steps; 0 is the insertion's), got {walk!r}"
            )
        self.feel.validate()
        if self.observation not in OBS_MODES:
            raise ValueError(
                f"task.observation must be one of {OBS_MODES}, got {self.observation!r}"
            )
        if self.masks not in MASK_SOURCES:
            raise ValueError(f"task.masks must be one of {MASK_SOURCES}, got {self.masks!r}")
        if self.touch_off_from_truth and not self.touch_off:
            raise ValueError("task.touch_off_from_truth needs task.touch_off=true")
        if self.view_rectification and not self.touch_off:
            raise ValueError(
                "task.view_rectification needs task.touch_off=true (the measured face)"
            )
        if len(self.obs_low) != 12 or len(self.obs_high) != 12:
            raise ValueError("task.obs_low and task.obs_high must have 12 values each")
        if any(h <= lo for lo, h in zip(self.obs_low, self.obs_high, strict=True)):
            raise ValueError("task.obs_high must exceed task.obs_low on every entry")


def search_scene() -> SceneConfig:
    """The search stage's scene, also the whole assembly's (one tool, one hole)."""
    # A 1 mm chamfer, as on a real fixture's mouth, the cameras zoomed on the mouth at the
    # resolution that keeps perception within the step budget (docs/search.md,
    # benchmarks/search_step.py), and the search tool's vertical float: MuJoCo's convex contact
    # separates sliding surfaces at μ × the sliding speed, and a peg held rigidly by a stiff
    # position-servoed arm cannot follow that (the face contact chatters, peaks of 77-244 N at
    # 25 N desired, benchmarks/search_contact.py); a 20 kN/m float lets the peg ride it out,
    # as the float unit of a real search tool does.
    return SceneConfig(
        hole=HoleConfig(chamfer_mm=1.0),
        camera=CameraConfig(fovy_deg=18.0, width=64, height=64),
        tool=ToolConfig(stiffness_n_per_m=20_000.0, damping_ratio=1.0),
    )


def search_control() -> ControlConfig:
    """The search stage's control layer: position in the plane, the force law along the axis."""
    # In the plane the policy commands position: with the force law's lateral gains the peg
    # yields to sliding friction (a 2 mm move lands 0.45 mm short and keeps drifting), and with
    # its rotational gains a peg overhanging the mouth tilts into it and catches the far rim
    # (40-70 N sideways). The law presses along the tool axis; pose is held otherwise.
    # Safety: sliding at up to 80 mm/s gives single-sample spikes (one 5 ms reading of 90-100 N
    # and 5 N·m amid 10-25 N: stick-slip) that a raw monitor takes for a collision (8 of 40
    # straight moves to the hole tripped), so the paper's 150 N and 3 N·m apply to the wrench
    # averaged over 15 ms, as on a real cell's filtered F/T signal; the raw cut-off, four times
    # them, only stops a contact that blows up (sliding readings reach 120 N and 6.8 N·m). The
    # guarded move stops a step at 30 N across the tool axis (sliding: about 10 N on top of the
    # arm's 8-9 N): a peg dipped into the mouth catches the far rim and would push on. It
    # presses 15 N (the paper 25 N), stops at 20 N across the axis (the paper's system 30 N)
    # and, when a drop halts a move, moves its target onto the tip.
    return ControlConfig(
        force=ForceControlConfig(desired_wrench=GENTLE_PRESS, ki=(0.0, 0.0, 4e-4, 0.0, 0.0, 0.0)),
        limits=LimitsConfig(max_force_n=600.0, max_torque_nm=12.0),
        guard=GuardConfig(
            average_samples=3,
            average_max_force_n=150.0,
            average_max_torque_nm=3.0,
            lateral_n=20.0,
            yield_at_halt=True,
        ),
    )


@dataclass(frozen=True)
class SearchEnvConfig:
    """Everything ``PegInHole-Search-v0`` is built from."""

    scene: SceneConfig = field(default_factory=search_scene)
    """Robot, peg, hole, cameras, contact model."""
    control: ControlConfig = field(default_factory=search_control)
    """Force law, interpolation, sensor, safety."""
    reward: SearchRewardConfig = field(default_factory=SearchRewardConfig)
    """The reward; its step limit follows the task."""
    task: SearchTaskConfig = field(default_factory=SearchTaskConfig)
    """Start, end, action and observation of the MDP."""
    detector: ContactStateConfig = field(default_factory=ContactStateConfig)
    """The drop detector that decides success."""
    randomize: PhysicsRandomizationConfig = field(default_factory=PhysicsRandomizationConfig)
    """Per-episode physics and sensing ranges (domain randomization; all off by default)."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range (before any
        model is built: a training run checks its env here before it writes anything)."""
        self.scene.validate()
        self.control.validate()
        self.task.validate()
        self.detector.validate()
        check_step_limit(self.reward.max_steps, self.task.max_steps, SearchRewardConfig().max_steps)
        SearchReward(self.task_reward())
        self.randomize.validate()

    def task_reward(self) -> SearchRewardConfig:
        """The reward as the env runs it: the task's step limit."""
        return replace(self.reward, max_steps=self.task.max_steps)
