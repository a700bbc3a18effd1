"""The scene as an MjSpec: the recorded models, the tool float, the shape registry, the physics
randomizer."""

from __future__ import annotations

import importlib.util
import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from peg_in_hole.config import override
from peg_in_hole.sim import (
    SHAPES,
    PhysicsRandomizationConfig,
    PhysicsRandomizer,
    SceneConfig,
    ToolConfig,
    build_mjcf,
    build_model,
    build_spec,
    names,
    shape,
)
from peg_in_hole.sim.shapes import REGISTRY

ROOT = Path(__file__).resolve().parent.parent
EQUIVALENCE = ROOT / "benchmarks" / "equivalence.py"


def arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every numeric array of a model, copied, by field name."""
    out = {}
    for name in dir(model):
        value = getattr(model, name, None) if not name.startswith("_") else None
        if isinstance(value, np.ndarray) and value.dtype != object:
            out[name] = value.copy()
    return out


def assert_same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    different = [k for k in a if a[k].tobytes() != b[k].tobytes() or a[k].shape != b[k].shape]
    assert not different, different


def test_the_models_equal_the_recorded_reference_field_by_field() -> None:
    # benchmarks/reference/equivalence.json holds the models of the MJCF-string scene.
    reference = json.loads((EQUIVALENCE.parent / "reference" / "equivalence.json").read_text())
    if reference["versions"]["mujoco"] != mujoco.__version__:
        pytest.skip(f"the reference was taken with mujoco {reference['versions']['mujoco']}")
    spec = importlib.util.spec_from_file_location("equivalence", EQUIVALENCE)
    assert spec is not None and spec.loader is not None
    module: Any = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for case, changes in module.SCENES.items():
        fields = module.model_fields(module._scene(changes))
        expected = reference["models"][case]
        assert [k for k in expected if fields.get(k) != expected[k]] == [], case


def test_build_model_compiles_build_spec() -> None:
    cfg = SceneConfig(tool=ToolConfig(stiffness_n_per_m=20_000.0))
    assert_same(arrays(build_model(cfg)), arrays(build_spec(cfg).compile()))


def test_the_mjcf_text_compiles_to_the_same_structure() -> None:
    # MuJoCo's XML writer keeps 6 significant digits: the same model up to rounding.
    model = build_model()
    back = mujoco.MjModel.from_xml_string(build_mjcf())
    for n in ("nbody", "njnt", "ngeom", "nsite", "ncam", "npair", "nu", "nsensor", "nmesh"):
        assert getattr(back, n) == getattr(model, n), n
    np.testing.assert_allclose(back.geom_size, model.geom_size, rtol=1e-5, atol=1e-9)


def test_the_names_the_tasks_use_are_in_the_model() -> None:
    m = build_model()
    for site in (names.FLANGE_SITE, names.FT_SITE, names.PEG_TIP_SITE, names.HOLE_MOUTH_SITE):
        assert m.site(site).id >= 0
    for joint in names.JOINTS:
        assert m.actuator(joint).trnid[0] == m.joint(joint).id
    assert m.sensor(names.FORCE_SENSOR).dim[0] == m.sensor(names.TORQUE_SENSOR).dim[0] == 3
    assert m.npair == m.ngeom - 10  # peg × each hole piece; not the table, block, base, 6 links


def test_a_rigid_tool_has_no_float_joint() -> None:
    m = build_model()
    assert m.njnt == 6 and m.nq == 6
    with pytest.raises(KeyError):
        m.joint(names.TOOL_FLOAT_JOINT)


@pytest.mark.parametrize(("stiffness", "ratio"), [(20_000.0, 1.0), (5_000.0, 0.5)])
def test_the_tool_float_is_a_damped_slide_along_the_tool_axis(
    stiffness: float, ratio: float
) -> None:
    cfg = SceneConfig(tool=ToolConfig(stiffness, ratio))
    m = build_model(cfg)
    j = m.joint(names.TOOL_FLOAT_JOINT)
    assert m.nq == 7 and j.type[0] == mujoco.mjtJoint.mjJNT_SLIDE
    assert m.body(j.bodyid[0]).name == names.PEG_BODY
    np.testing.assert_array_equal(j.axis, [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(m.jnt_range[j.id], [-0.01, 0.01])
    assert m.jnt_stiffness[j.id] == stiffness
    critical = 2 * math.sqrt(stiffness * cfg.peg.mass_kg)
    assert m.dof_damping[j.dofadr[0]] == pytest.approx(ratio * critical, rel=1e-5)


@pytest.mark.parametrize(
    ("tool", "message"),
    [
        (ToolConfig(-1.0), "tool.stiffness_n_per_m must be"),
        (ToolConfig(math.nan), "tool.stiffness_n_per_m must be"),
        (ToolConfig(1000.0, -0.1), "tool.damping_ratio must be"),
        (ToolConfig(1000.0, math.inf), "tool.damping_ratio must be"),
    ],
)
def test_invalid_tools_are_refused(tool: ToolConfig, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        build_spec(SceneConfig(tool=tool))


def test_the_tool_is_the_last_scene_field() -> None:
    assert list(SceneConfig.__dataclass_fields__)[-1] == "tool"


def test_the_registry_is_the_list_of_shapes() -> None:
    assert SHAPES == tuple(REGISTRY) == ("cylinder", "square", "triangle")
    for name in SHAPES:
        assert shape(name).name == name
    with pytest.raises(ValueError, match=r"shape must be one of \('cylinder', 'square'"):
        shape("hexagon")
    with pytest.raises(ValueError, match=r"peg\.shape must be one of"):
        build_spec(override(SceneConfig(), {"peg.shape": "hexagon"}))


@pytest.mark.parametrize(
    ("name", "sides", "vertex"),
    [
        ("cylinder", 8, (0.011, 0.011 * math.tan(math.pi / 8))),
        ("square", 4, (0.011, 0.011)),
        ("triangle", 3, (2 * (0.02 / (2 * math.sqrt(3)) + 0.001), 0.0)),
    ],
)
def test_outlines_keep_the_clearance_to_every_face(
    name: str, sides: int, vertex: tuple[float, float]
) -> None:
    size, grow = 0.02, 0.001
    pts = shape(name).outline(size, grow=grow, sides=8)
    assert len(pts) == sides
    assert pts[0] == pytest.approx(vertex)  # a face centred on +x, or a vertex on +x
    apothem = size / shape(name).size_per_apothem + grow
    for k in range(sides):  # every face's midpoint lies at the apothem
        (x0, y0), (x1, y1) = pts[k], pts[(k + 1) % sides]
        assert math.hypot((x0 + x1) / 2, (y0 + y1) / 2) == pytest.approx(apothem)


def test_drawings_are_the_true_sections() -> None:
    circle = shape("cylinder").drawing(0.02, points=32)
    assert len(circle) == 32
    assert all(math.hypot(x, y) == pytest.approx(0.01) for x, y in circle)
    for name in ("square", "triangle"):
        assert shape(name).drawing(0.02) == shape(name).outline(0.02)


@pytest.mark.parametrize(
    ("name", "geom_type"),
    [
        ("cylinder", mujoco.mjtGeom.mjGEOM_CYLINDER),
        ("square", mujoco.mjtGeom.mjGEOM_BOX),
        ("triangle", mujoco.mjtGeom.mjGEOM_MESH),
    ],
)
def test_each_shape_builds_its_peg_geom(name: str, geom_type: mujoco.mjtGeom) -> None:
    m = build_model(override(SceneConfig(), {"peg.shape": name}))
    peg = m.geom(names.PEG_GEOM_PREFIX)
    assert peg.type[0] == geom_type
    assert m.body_mass[m.body(names.PEG_BODY).id] == pytest.approx(0.25)


def test_an_empty_physics_randomizer_changes_nothing_and_draws_nothing() -> None:
    model = build_model()
    nominal = arrays(model)
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    randomizer = PhysicsRandomizer(model, PhysicsRandomizationConfig())
    assert randomizer.sample(rng) == {}
    assert rng.bit_generator.state == state
    assert_same(arrays(model), nominal)


WIDE = PhysicsRandomizationConfig(
    friction_scale=(0.5, 1.5),
    peg_mass_scale=(0.8, 1.2),
    hole_shift_mm=(-2.0, 2.0),
    ft_force_bias_n=(-1.0, 1.0),
    ft_torque_bias_nm=(-0.05, 0.05),
    ft_noise_scale=(0.5, 2.0),
)


def test_a_physics_sample_changes_what_it_says_and_restore_puts_it_back() -> None:
    model = build_model(SceneConfig(tool=ToolConfig(20_000.0)))
    nominal = arrays(model)
    randomizer = PhysicsRandomizer(model, WIDE)
    drawn = randomizer.sample(np.random.default_rng(5))
    assert drawn == PhysicsRandomizer(build_model(), WIDE).sample(np.random.default_rng(5))
    for key, (lo, hi) in (
        ("friction_scale", WIDE.friction_scale),
        ("peg_mass_scale", WIDE.peg_mass_scale),
        ("hole_shift_x_mm", WIDE.hole_shift_mm),
        ("ft_force_bias_z_n", WIDE.ft_force_bias_n),
        ("ft_torque_bias_x_nm", WIDE.ft_torque_bias_nm),
        ("ft_noise_scale", WIDE.ft_noise_scale),
    ):
        assert lo <= drawn[key] <= hi, key
    s = drawn["friction_scale"]
    np.testing.assert_array_equal(model.pair_friction[:, :2], nominal["pair_friction"][:, :2] * s)
    np.testing.assert_array_equal(model.pair_friction[:, 2:], nominal["pair_friction"][:, 2:])
    peg = model.body(names.PEG_BODY).id
    k = drawn["peg_mass_scale"]
    assert model.body_mass[peg] == nominal["body_mass"][peg] * k
    np.testing.assert_array_equal(model.body_inertia[peg], nominal["body_inertia"][peg] * k)
    others = np.arange(model.nbody) != peg
    np.testing.assert_array_equal(model.body_mass[others], nominal["body_mass"][others])
    hole = model.body(names.HOLE_BODY).id
    shift = np.array([drawn["hole_shift_x_mm"], drawn["hole_shift_y_mm"]]) * 1e-3
    np.testing.assert_allclose(model.body_pos[hole, :2], nominal["body_pos"][hole, :2] + shift)
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)  # the edited model still steps
    assert np.isfinite(data.qacc).all()
    randomizer.restore()
    assert_same(arrays(model), nominal)


def test_a_physics_sample_starts_from_nominal() -> None:
    model = build_model()
    nominal = arrays(model)
    cfg = PhysicsRandomizationConfig(friction_scale=(0.5, 1.5))
    randomizer = PhysicsRandomizer(model, cfg)
    rng = np.random.default_rng(0)
    first = randomizer.sample(rng)["friction_scale"]
    second = randomizer.sample(rng)["friction_scale"]
    expected = nominal["pair_friction"][:, 0] * second
    assert first != second
    np.testing.assert_array_equal(model.pair_friction[:, 0], expected)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"friction_scale": (1.5, 0.5)},
            "randomize.friction_scale must be finite with low <= high",
        ),
        ({"peg_mass_scale": (0.0, 1.0)}, "randomize.peg_mass_scale must be > 0"),
        ({"hole_shift_mm": (0.0, math.inf)}, "randomize.hole_shift_mm must be finite"),
    ],
)
def test_invalid_physics_ranges_are_refused(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PhysicsRandomizer(build_model(), replace(PhysicsRandomizationConfig(), **changes))
