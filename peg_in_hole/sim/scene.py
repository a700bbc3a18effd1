"""The scene, built with ``mujoco.MjSpec`` from typed configs: UR5e, F/T sensor, peg, hole, cameras.

Frames: world z up; the robot's base at the world origin on the table top (z = 0). The peg
hangs from the flange along the flange's z axis; the hole block stands on the table with its
mouth at ``HoleConfig.position`` and its axis tilted by ``HoleConfig.tilt_deg``.

Only the peg–hole pairs can collide: every geom has contype = conaffinity = 0 and the model
lists explicit contact pairs between each peg geom and each hole piece.

The scene was MJCF text before it was an MjSpec: values go into the spec rounded as that text
wrote them (:mod:`peg_in_hole.sim.rounding`), so the models are bit-identical.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from peg_in_hole.sim import names, ur5e
from peg_in_hole.sim.materials import material
from peg_in_hole.sim.rounding import written, written_all
from peg_in_hole.sim.scene_config import (
    CameraConfig,
    ContactConfig,
    PegConfig,
    RobotConfig,
    SceneConfig,
    ToolConfig,
)
from peg_in_hole.sim.shapes import hole_pieces, shape

PEG_RGBA = (0.85, 0.55, 0.2, 1.0)
"""Colour of the peg."""
HOLE_RGBA = (0.45, 0.5, 0.6, 1.0)
"""Colour of the hole block."""
_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
_NO_COLLISION = ur5e.NO_COLLISION  # only the explicit peg–hole pairs collide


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


def _site(
    body: mujoco.MjsBody, name: str, radius: float, pos: tuple[float, float, float] = (0, 0, 0)
) -> None:
    site = body.add_site(name=name, pos=list(pos))
    site.size[0] = radius  # a sphere (the other sizes keep their defaults, as in MJCF)


def _peg(spec: mujoco.MjSpec, flange: mujoco.MjsBody, cfg: SceneConfig) -> None:
    """The peg body under the flange: the tool float (if any), the F/T site, the geom, the tip."""
    p, tool = cfg.peg, cfg.tool
    size, length = p.size_mm * 1e-3, p.length_mm * 1e-3
    body = flange.add_body(name=names.PEG_BODY, gravcomp=1.0)
    if tool.stiffness_n_per_m > 0:
        damping = 2 * tool.damping_ratio * math.sqrt(tool.stiffness_n_per_m * p.mass_kg)
        joint = body.add_joint(
            name=names.TOOL_FLOAT_JOINT,
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0, 0, 1],
            range=[-0.01, 0.01],
        )
        joint.stiffness[0] = written(tool.stiffness_n_per_m, ".6g")
        joint.damping[0] = written(damping, ".6g")
    _site(body, names.FT_SITE, 0.004)
    geom = shape(p.shape).add_peg(spec, body, size, length)
    geom.name, geom.rgba, geom.mass = names.PEG_GEOM_PREFIX, PEG_RGBA, p.mass_kg
    geom.contype = geom.conaffinity = 0
    _site(body, names.PEG_TIP_SITE, 0.002, pos=(0, 0, length))


def _hole(spec: mujoco.MjSpec, cfg: SceneConfig) -> list[str]:
    """The hole body; returns its collision geom names."""
    h, p = cfg.hole, cfg.peg
    polygon = shape(p.shape).outline(p.size_mm * 1e-3, grow=h.clearance_mm * 0.5e-3, sides=h.pieces)
    # The peg hangs tip-down (its frame is the world's turned about x by π), which mirrors y;
    # the outlines are symmetric about x, so the hole uses the same polygon.
    pieces = hole_pieces(
        polygon, h.depth_mm * 1e-3, h.wall_mm * 1e-3, h.chamfer_mm * 1e-3, h.edge_radius_mm * 1e-3
    )
    body = spec.worldbody.add_body(
        name=names.HOLE_BODY, pos=written_all(h.position), quat=written_all(hole_quat(h.tilt_deg))
    )
    geom_names = []
    for k, piece in enumerate(pieces):
        name = f"{names.HOLE_GEOM_PREFIX}{k}"
        geom_names.append(name)
        geom = body.add_geom(
            name=name,
            pos=written_all(piece.pos),
            quat=written_all(_quat_yaw(piece.yaw)),
            rgba=HOLE_RGBA,
            **_NO_COLLISION,
        )
        if piece.kind == "box":
            geom.type, geom.size = mujoco.mjtGeom.mjGEOM_BOX, written_all(piece.size)
        else:
            mesh = f"hole_collar{k}"
            spec.add_mesh(name=mesh, uservert=written_all(np.ravel(piece.vertices)))
            geom.type, geom.meshname = mujoco.mjtGeom.mjGEOM_MESH, mesh
    depth = h.depth_mm * 1e-3
    span = max(abs(v) for xy in polygon for v in xy) + h.wall_mm * 1e-3
    bottom = f"{names.HOLE_GEOM_PREFIX}{len(pieces)}"
    geom_names.append(bottom)
    body.add_geom(
        name=bottom,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[span, span, 0.005],
        pos=[0, 0, -depth - 0.005],
        rgba=HOLE_RGBA,
        **_NO_COLLISION,
    )
    _site(body, names.HOLE_MOUTH_SITE, 0.002)
    _site(body, names.HOLE_BOTTOM_SITE, 0.002, pos=(0, 0, -depth))
    return geom_names


def _cameras(spec: mujoco.MjSpec, cfg: SceneConfig) -> None:
    c, mouth = cfg.camera, np.asarray(cfg.hole.position)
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
        camera = spec.worldbody.add_camera(name=name, pos=written_all(pos), fovy=c.fovy_deg)
        camera.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
        camera.alt.xyaxes = written_all((*right, *up))


def _settings(spec: mujoco.MjSpec, cfg: SceneConfig) -> None:
    """Compiler, solver and offscreen-rendering settings."""
    c, cam = cfg.contact, cfg.camera
    spec.modelname = "peg_in_hole"
    spec.compiler.degree, spec.compiler.autolimits = False, True
    opt = spec.option
    opt.timestep, opt.integrator = c.timestep_s, mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.cone, opt.iterations, opt.ls_iterations = _CONES[c.cone], c.iterations, 10
    opt.ccd_tolerance = c.ccd_tolerance
    if not c.multiccd:
        opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_MULTICCD
    spec.visual.global_.offwidth, spec.visual.global_.offheight = cam.width, cam.height
    spec.visual.quality.shadowsize, spec.visual.quality.offsamples = 0, 0


def build_spec(cfg: SceneConfig | None = None) -> mujoco.MjSpec:
    """The scene as an editable ``mujoco.MjSpec`` (compile it with ``spec.compile()``)."""
    cfg = SceneConfig() if cfg is None else cfg
    cfg.validate()
    spec = mujoco.MjSpec()
    _settings(spec, cfg)
    world = spec.worldbody
    world.add_light(pos=[0.4, 0.1, 1.2], dir=[0, 0, -1], castshadow=False)
    table_top = 0.0
    world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.6, 0.6, 0.02],
        pos=[0.3, 0, table_top - 0.02],
        rgba=(0.55, 0.45, 0.35, 1.0),
        **_NO_COLLISION,
    )
    x, y, z = cfg.hole.position
    half = max(z - table_top - cfg.hole.depth_mm * 1e-3 - 0.01, 0.001) / 2
    world.add_geom(
        name=names.HOLE_BASE_GEOM,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.05, 0.05, half],
        pos=[x, y, half],
        rgba=HOLE_RGBA,
        **_NO_COLLISION,
    )
    _cameras(spec, cfg)
    base = world.add_body(name="base")
    base.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.075, 0.04, 0.0],
        pos=[0, 0, 0.04],
        rgba=(0.3, 0.3, 0.35, 1.0),
        group=1,
        **_NO_COLLISION,
    )
    _peg(spec, ur5e.add_arm(base, cfg.robot.armature), cfg)
    hole_geoms = _hole(spec, cfg)
    mat = material(cfg.contact.material)
    for g in hole_geoms:
        pair = spec.add_pair(
            geomname1=names.PEG_GEOM_PREFIX,
            geomname2=g,
            condim=3,
            friction=[mat.friction, mat.friction, 0.005, 0.0001, 0.0001],
            solref=[mat.timeconst_s, mat.dampratio],
        )
        pair.solimp[:3] = written_all(mat.solimp)
    ur5e.add_servos(spec, cfg.robot.kp, cfg.robot.damping_ratio, cfg.robot.armature)
    for name, kind in (
        (names.FORCE_SENSOR, mujoco.mjtSensor.mjSENS_FORCE),
        (names.TORQUE_SENSOR, mujoco.mjtSensor.mjSENS_TORQUE),
    ):
        spec.add_sensor(
            name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=names.FT_SITE
        )
    return spec


def build_mjcf(cfg: SceneConfig | None = None) -> str:
    """The scene as MJCF text (``build_spec(cfg).to_xml()``), for reading or other tools.

    MuJoCo's XML writer keeps 6 significant digits, so a model compiled from this text differs
    from :func:`build_model`'s in the last digits; build models with :func:`build_model` (or
    edit :func:`build_spec`'s spec).
    """
    out: str = build_spec(cfg).to_xml()
    return out


def build_model(cfg: SceneConfig | None = None) -> mujoco.MjModel:
    """Compile the scene into a MuJoCo model."""
    model: mujoco.MjModel = build_spec(cfg).compile()
    return model


__all__ = [
    "CameraConfig",
    "ContactConfig",
    "PegConfig",
    "RobotConfig",
    "SceneConfig",
    "ToolConfig",
    "build_mjcf",
    "build_model",
    "build_spec",
    "hole_quat",
]
