"""The MJCF scene, built in code from typed configs: UR5e, F/T sensor, peg, hole, table, cameras.

Frames: world z up; the robot's base at the world origin on the table top (z = 0). The peg
hangs from the flange along the flange's z axis; the hole block stands on the table with its
mouth at ``HoleConfig.position`` and its axis tilted by ``HoleConfig.tilt_deg``.

Only the peg–hole pairs can collide: every geom has contype = conaffinity = 0 and the model
lists explicit ``<pair>`` elements between each peg geom and each hole piece.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from peg_in_hole.sim import names, ur5e
from peg_in_hole.sim.materials import MATERIALS, material
from peg_in_hole.sim.shapes import SHAPES, hole_pieces, outline, peg_prism_vertices


@dataclass(frozen=True)
class PegConfig:
    """The peg held by the robot."""

    shape: str = "cylinder"
    """Cross-section: "cylinder", "square" or "triangle"."""
    size_mm: float = 20.0
    """Diameter (cylinder) or side length (square, triangle), mm."""
    length_mm: float = 50.0
    """Length from the flange face to the tip, mm."""
    mass_kg: float = 0.25
    """Mass of the peg, kg."""


@dataclass(frozen=True)
class HoleConfig:
    """The hole block fixed on the table."""

    clearance_mm: float = 1.0
    """Diametral clearance between peg and hole, mm (paper §4.2: 1 mm)."""
    depth_mm: float = 15.0
    """Depth from the mouth to the bottom face, mm (at least the success depth)."""
    chamfer_mm: float = 0.0
    """45° chamfer at the mouth, mm (0 for a sharp edge)."""
    wall_mm: float = 30.0
    """Thickness of the wall pieces around the outline, mm (the top face's width)."""
    pieces: int = 8
    """Wall pieces of a cylindrical hole (faces of the polygon around the circle). Every face is
    clearance/2 from the peg; the corners leave gaps of R(1/cos(π/n) − 1): 0.87 mm for 8 pieces
    on a 20 mm peg (0.37 mm for 12, which chattered more often on the rim: see the README)."""
    position: tuple[float, float, float] = (0.45, 0.10, 0.08)
    """World position of the mouth centre, m."""
    tilt_deg: tuple[float, float] = (0.0, 0.0)
    """Tilt of the hole's axis about world x then y, degrees."""


@dataclass(frozen=True)
class RobotConfig:
    """The arm's joint servos."""

    kp: tuple[float, ...] = (40000.0, 40000.0, 20000.0, 4000.0, 4000.0, 2000.0)
    """Position gains of the joint servos, N·m/rad."""
    damping_ratio: float = 1.0
    """Servo damping as a ratio of critical damping at the joint's armature."""
    armature: tuple[float, ...] = (2.0, 2.0, 1.0, 0.2, 0.2, 0.1)
    """Reflected rotor inertia of each joint, kg·m²."""


@dataclass(frozen=True)
class ContactConfig:
    """Physics and contact model settings; see benchmarks/sim_throughput.py for their cost."""

    timestep_s: float = 0.001
    """Physics time step, s."""
    material: str = "aluminium_6061"
    """Material preset of the peg–hole pair (see :data:`peg_in_hole.sim.materials.MATERIALS`)."""
    cone: str = "elliptic"
    """Friction cone: "pyramidal" or "elliptic"."""
    multiccd: bool = True
    """Several contacts per convex pair (keeps flat faces from rocking on one point)."""
    iterations: int = 50
    """Constraint solver iterations."""


@dataclass(frozen=True)
class CameraConfig:
    """The two cameras of the search stage (paper Fig. 7)."""

    distance_m: float = 0.25
    """Distance from the hole mouth, m."""
    elevation_deg: float = 35.0
    """Angle above the table plane, degrees."""
    fovy_deg: float = 30.0
    """Vertical field of view, degrees."""
    width: int = 128
    """Image width, pixels (the offscreen buffer matches it)."""
    height: int = 128
    """Image height, pixels."""


@dataclass(frozen=True)
class SceneConfig:
    """Everything the MJCF is built from."""

    peg: PegConfig = field(default_factory=PegConfig)
    """The peg."""
    hole: HoleConfig = field(default_factory=HoleConfig)
    """The hole."""
    robot: RobotConfig = field(default_factory=RobotConfig)
    """The arm's servos."""
    contact: ContactConfig = field(default_factory=ContactConfig)
    """Physics and contact settings."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """The cameras."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        p, h, c = self.peg, self.hole, self.contact
        if p.shape not in SHAPES:
            raise ValueError(f"peg.shape must be one of {SHAPES}, got {p.shape!r}")
        for name, value in (
            ("peg.size_mm", p.size_mm),
            ("peg.length_mm", p.length_mm),
            ("peg.mass_kg", p.mass_kg),
            ("hole.depth_mm", h.depth_mm),
            ("hole.wall_mm", h.wall_mm),
            ("contact.timestep_s", c.timestep_s),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not (math.isfinite(h.clearance_mm) and h.clearance_mm > 0):
            raise ValueError(f"hole.clearance_mm must be > 0, got {h.clearance_mm!r}")
        if not (0 <= h.chamfer_mm < min(h.depth_mm, h.wall_mm)):
            raise ValueError(
                f"hole.chamfer_mm must be in [0, {min(h.depth_mm, h.wall_mm):g}), "
                f"got {h.chamfer_mm!r}"
            )
        if not isinstance(h.pieces, int) or h.pieces < 4:
            raise ValueError(f"hole.pieces must be an integer >= 4, got {h.pieces!r}")
        if c.material not in MATERIALS:
            raise ValueError(
                f"contact.material must be one of {tuple(MATERIALS)}, got {c.material!r}"
            )
        if c.cone not in ("pyramidal", "elliptic"):
            raise ValueError(
                f"contact.cone must be one of ('pyramidal', 'elliptic'), got {c.cone!r}"
            )
        if p.length_mm <= h.depth_mm * 0.5:
            raise ValueError("peg.length_mm must exceed half the hole depth")


def _f(values: object) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)  # type: ignore[attr-defined]


def _quat_rx(angle: float) -> tuple[float, float, float, float]:
    return (math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0)


def _quat_yaw(angle: float) -> tuple[float, float, float, float]:
    return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


def hole_quat(tilt_deg: tuple[float, float]) -> np.ndarray:
    """The hole body's orientation: rotation about world x by tilt[0], then about world y."""
    qx = np.array(_quat_rx(math.radians(tilt_deg[0])))
    ay = math.radians(tilt_deg[1])
    qy = np.array([math.cos(ay / 2), 0.0, math.sin(ay / 2), 0.0])
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, qy, qx)
    return out


def _link_inertia(i: int) -> tuple[str, str]:
    """Position of the COM (in the MJCF link body frame) and a diagonal inertia estimate."""
    # The published COM is in DH frame i = body frame · Tz(d) · Tx(a) · Rx(α).
    cx, cy, cz = ur5e.LINK_COM[i]
    ca, sa = math.cos(ur5e.DH_ALPHA[i]), math.sin(ur5e.DH_ALPHA[i])
    com = (cx + ur5e.DH_A[i], cy * ca - cz * sa, cy * sa + cz * ca + ur5e.DH_D[i])
    m, r = ur5e.LINK_MASS[i], ur5e.LINK_RADIUS[i]
    length = max(abs(ur5e.DH_A[i]), abs(ur5e.DH_D[i]), 0.1)
    side = m * (3 * r * r + length * length) / 12  # a solid cylinder of the link's length
    return _f(com), _f((side, side, m * r * r / 2))


def _arm(cfg: SceneConfig) -> tuple[str, str]:
    """Nested link bodies from the DH table, with the peg at the end; returns (bodies, closing)."""
    xml = []
    for i, joint in enumerate(names.JOINTS):
        com, inertia = _link_inertia(i)
        r = ur5e.LINK_RADIUS[i]
        if i == 0:
            pos, quat = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)
        else:
            pos = (ur5e.DH_A[i - 1], 0.0, ur5e.DH_D[i - 1])
            quat = _quat_rx(ur5e.DH_ALPHA[i - 1])
        a, d = ur5e.DH_A[i], ur5e.DH_D[i]
        end = (a, 0.0, d)
        limit = ur5e.JOINT_LIMIT[i]
        xml.append(
            f'<body name="{names.LINK_BODIES[i]}" pos="{_f(pos)}" quat="{_f(quat)}" gravcomp="1">'
            f'<joint name="{joint}" axis="0 0 1" range="{-limit:.6f} {limit:.6f}" '
            f'armature="{cfg.robot.armature[i]}"/>'
            f'<inertial pos="{com}" mass="{ur5e.LINK_MASS[i]}" diaginertia="{inertia}"/>'
            f'<geom type="capsule" fromto="0 0 0 {_f(end)}" size="{r}" rgba="0.7 0.72 0.75 1" '
            f'contype="0" conaffinity="0" group="1"/>'
        )
    # Flange: DH frame 6, at the end of the last link.
    xml.append(
        f'<body name="flange" pos="0 0 {ur5e.DH_D[5]}" gravcomp="1">'
        f'<site name="{names.FLANGE_SITE}" size="0.005"/>' + _peg(cfg) + "</body>"
    )
    return "".join(xml), "</body>" * len(names.JOINTS)


def _peg(cfg: SceneConfig) -> str:
    p = cfg.peg
    size, length = p.size_mm * 1e-3, p.length_mm * 1e-3
    col = f'contype="0" conaffinity="0" rgba="0.85 0.55 0.2 1" mass="{p.mass_kg}"'
    if p.shape == "cylinder":
        geom = (
            f'<geom name="{names.PEG_GEOM_PREFIX}" type="cylinder" size="{size / 2} {length / 2}" '
            f'pos="0 0 {length / 2}" {col}/>'
        )
    elif p.shape == "square":
        geom = (
            f'<geom name="{names.PEG_GEOM_PREFIX}" type="box" '
            f'size="{size / 2} {size / 2} {length / 2}" pos="0 0 {length / 2}" {col}/>'
        )
    else:
        geom = f'<geom name="{names.PEG_GEOM_PREFIX}" type="mesh" mesh="peg_mesh" {col}/>'
    return (
        f'<body name="{names.PEG_BODY}" gravcomp="1">'
        f'<site name="{names.FT_SITE}" size="0.004"/>'
        f"{geom}"
        f'<site name="{names.PEG_TIP_SITE}" pos="0 0 {length}" size="0.002"/>'
        "</body>"
    )


def _hole(cfg: SceneConfig) -> tuple[str, list[str], str]:
    """The hole body, its collision geom names and its mesh assets."""
    h, p = cfg.hole, cfg.peg
    polygon = outline(p.shape, p.size_mm * 1e-3, grow=h.clearance_mm * 0.5e-3, sides=h.pieces)
    # The peg hangs tip-down (its frame is the world's turned about x by π), which mirrors y;
    # the outlines are symmetric about x, so the hole uses the same polygon.
    pieces = hole_pieces(polygon, h.depth_mm * 1e-3, h.wall_mm * 1e-3, h.chamfer_mm * 1e-3)
    geoms, geom_names, assets = [], [], []
    style = 'contype="0" conaffinity="0" rgba="0.45 0.5 0.6 1"'
    for k, piece in enumerate(pieces):
        name = f"{names.HOLE_GEOM_PREFIX}{k}"
        geom_names.append(name)
        quat = _f(_quat_yaw(piece.yaw))
        if piece.kind == "box":
            geoms.append(
                f'<geom name="{name}" type="box" size="{_f(piece.size)}" pos="{_f(piece.pos)}" '
                f'quat="{quat}" {style}/>'
            )
        else:
            mesh = f"hole_collar{k}"
            assets.append(f'<mesh name="{mesh}" vertex="{_f(np.ravel(piece.vertices))}"/>')
            geoms.append(
                f'<geom name="{name}" type="mesh" mesh="{mesh}" pos="{_f(piece.pos)}" '
                f'quat="{quat}" {style}/>'
            )
    depth = h.depth_mm * 1e-3
    span = max(abs(v) for xy in polygon for v in xy) + h.wall_mm * 1e-3
    bottom = f"{names.HOLE_GEOM_PREFIX}{len(pieces)}"
    geom_names.append(bottom)
    geoms.append(
        f'<geom name="{bottom}" type="box" size="{span} {span} 0.005" pos="0 0 {-depth - 0.005}" '
        f"{style}/>"
    )
    body = (
        f'<body name="{names.HOLE_BODY}" pos="{_f(h.position)}" quat="{_f(hole_quat(h.tilt_deg))}">'
        + "".join(geoms)
        + f'<site name="{names.HOLE_MOUTH_SITE}" size="0.002"/>'
        + f'<site name="{names.HOLE_BOTTOM_SITE}" pos="0 0 {-depth}" size="0.002"/>'
        + "</body>"
    )
    return body, geom_names, "".join(assets)


def _cameras(cfg: SceneConfig) -> str:
    c, mouth = cfg.camera, np.asarray(cfg.hole.position)
    out = []
    el = math.radians(c.elevation_deg)
    # Front looks along +x... both in the xoy plane 90° apart, each aimed at the mouth.
    for name, azimuth in zip(names.CAMERAS, (math.pi, -math.pi / 2), strict=True):
        direction = np.array(
            [math.cos(azimuth) * math.cos(el), math.sin(azimuth) * math.cos(el), math.sin(el)]
        )
        pos = mouth + c.distance_m * direction
        forward = -direction
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        out.append(
            f'<camera name="{name}" pos="{_f(pos)}" xyaxes="{_f(right)} {_f(up)}" fovy="{c.fovy_deg}"/>'
        )
    return "".join(out)


def build_mjcf(cfg: SceneConfig | None = None) -> str:
    """The scene as an MJCF string."""
    cfg = SceneConfig() if cfg is None else cfg
    cfg.validate()
    mat = material(cfg.contact.material)
    arm, close = _arm(cfg)
    hole, hole_geoms, hole_assets = _hole(cfg)
    peg_assets = ""
    if cfg.peg.shape == "triangle":
        verts = peg_prism_vertices("triangle", cfg.peg.size_mm * 1e-3, cfg.peg.length_mm * 1e-3)
        peg_assets = f'<mesh name="peg_mesh" vertex="{_f(np.ravel(verts))}"/>'
    solref = f"{mat.timeconst_s} {mat.dampratio}"
    pairs = "".join(
        f'<pair geom1="{names.PEG_GEOM_PREFIX}" geom2="{g}" condim="3" '
        f'friction="{mat.friction} {mat.friction} 0.005 0.0001 0.0001" '
        f'solref="{solref}" solimp="{_f(mat.solimp)}"/>'
        for g in hole_geoms
    )
    actuators = []
    for i, joint in enumerate(names.JOINTS):
        kp = cfg.robot.kp[i]
        kv = 2 * cfg.robot.damping_ratio * math.sqrt(kp * cfg.robot.armature[i])
        tau = ur5e.JOINT_TORQUE[i]
        limit = ur5e.JOINT_LIMIT[i]
        actuators.append(
            f'<position name="{joint}" joint="{joint}" kp="{kp}" kv="{kv:.6g}" '
            f'ctrlrange="{-limit:.6f} {limit:.6f}" forcerange="{-tau} {tau}"/>'
        )
    c, cam = cfg.contact, cfg.camera
    table_top = 0.0
    block_h = cfg.hole.position[2] - table_top
    return f"""<mujoco model="peg_in_hole">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{c.timestep_s}" integrator="implicitfast" cone="{c.cone}"
          iterations="{c.iterations}" ls_iterations="10">
    <flag multiccd="{"enable" if c.multiccd else "disable"}"/>
  </option>
  <visual>
    <global offwidth="{cam.width}" offheight="{cam.height}"/>
    <quality shadowsize="0" offsamples="0"/>
  </visual>
  <asset>{peg_assets}{hole_assets}</asset>
  <worldbody>
    <light pos="0.4 0.1 1.2" dir="0 0 -1" castshadow="false"/>
    <geom name="table" type="box" size="0.6 0.6 0.02" pos="0.3 0 {table_top - 0.02}"
          rgba="0.55 0.45 0.35 1" contype="0" conaffinity="0"/>
    <geom name="hole_block_base" type="box" size="0.05 0.05 {max(block_h - cfg.hole.depth_mm * 1e-3 - 0.01, 0.001) / 2}"
          pos="{cfg.hole.position[0]} {cfg.hole.position[1]} {max(block_h - cfg.hole.depth_mm * 1e-3 - 0.01, 0.001) / 2}"
          rgba="0.45 0.5 0.6 1" contype="0" conaffinity="0"/>
    {_cameras(cfg)}
    <body name="base" pos="0 0 0">
      <geom type="cylinder" size="0.075 0.04" pos="0 0 0.04" rgba="0.3 0.3 0.35 1"
            contype="0" conaffinity="0" group="1"/>
      {arm}{close}
    </body>
    {hole}
  </worldbody>
  <contact>{pairs}</contact>
  <actuator>{"".join(actuators)}</actuator>
  <sensor>
    <force name="{names.FORCE_SENSOR}" site="{names.FT_SITE}"/>
    <torque name="{names.TORQUE_SENSOR}" site="{names.FT_SITE}"/>
  </sensor>
</mujoco>
"""


def with_tool_float(mjcf: str, stiffness: float, damping_ratio: float, mass_kg: float) -> str:
    """The scene with a passive spring along the tool axis between the F/T sensor and the peg.

    A float unit of this kind (the vertical compliance of a search end-effector) lets the peg
    ride over the face while the arm stays stiff. The sensor measures the spring's force.
    ``stiffness`` N/m; damping from ``damping_ratio`` at the peg's mass.
    """
    if not (math.isfinite(stiffness) and stiffness > 0):
        raise ValueError(f"tool.stiffness_n_per_m must be a finite number > 0, got {stiffness!r}")
    if not (math.isfinite(damping_ratio) and damping_ratio >= 0):
        raise ValueError(f"tool.damping_ratio must be a finite number >= 0, got {damping_ratio!r}")
    damping = 2 * damping_ratio * math.sqrt(stiffness * mass_kg)
    anchor = f'<body name="{names.PEG_BODY}" gravcomp="1">'
    if mjcf.count(anchor) != 1:
        raise ValueError("the scene has no peg body to float")
    joint = (
        f'<joint name="{names.TOOL_FLOAT_JOINT}" type="slide" axis="0 0 1" '
        f'stiffness="{stiffness:.6g}" damping="{damping:.6g}" range="-0.01 0.01"/>'
    )
    return mjcf.replace(anchor, anchor + joint)


def build_model(cfg: SceneConfig | None = None) -> mujoco.MjModel:
    """Compile the scene into a MuJoCo model."""
    return mujoco.MjModel.from_xml_string(build_mjcf(cfg))
