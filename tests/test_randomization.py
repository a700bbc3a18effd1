"""Domain randomization in the envs: seeded draws inside their ranges, a model left as it was
when off, the tilted hole's two frames (the real one scores, the nominal one is observed),
control latency, sensor errors, and starting a training from a trained policy."""

from __future__ import annotations

import argparse
import math
import re
from dataclasses import fields, replace

import mujoco
import numpy as np
import pytest
from test_scene import arrays, assert_same

from peg_in_hole.agents.algorithms import make_model
from peg_in_hole.agents.checkpoints import load_normalizer
from peg_in_hole.agents.training import (
    TrainConfig,
    default_train_config,
    init_source,
    initialize_from,
    make_vec_env,
)
from peg_in_hole.cli.flags import randomize_changes
from peg_in_hole.config import override
from peg_in_hole.control import ComplianceController, ControlConfig
from peg_in_hole.envs.insertion import InsertionEnv, InsertionEnvConfig, InsertionTaskConfig
from peg_in_hole.envs.registry import paper_config, task
from peg_in_hole.experiments.protocol import EvalConfig, evaluate
from peg_in_hole.sim import SceneConfig, build_model, names
from peg_in_hole.sim.randomize import (
    DEFAULT_RANDOMIZATION,
    PhysicsRandomizationConfig,
    PhysicsRandomizer,
)


def _env(randomize: PhysicsRandomizationConfig = DEFAULT_RANDOMIZATION) -> InsertionEnv:
    return InsertionEnv(replace(paper_config("insertion"), randomize=randomize))


def test_the_same_seed_draws_the_same_episode_and_another_seed_another() -> None:
    a, b = _env(), _env()
    _, ia = a.reset(seed=11)
    _, ib = b.reset(seed=12)
    assert ib["randomization"] != ia["randomization"]
    _, ib = b.reset(seed=11)
    assert ia["randomization"] == ib["randomization"]
    action = np.array([0.2, -0.1, -1.0, 0.0, 0.0, 0.0])
    for _ in range(3):
        oa, ra, _, _, fa = a.step(action)
        ob, rb, _, _, fb = b.step(action)
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb and fa["max_force_n"] == fb["max_force_n"]


def test_every_draw_lies_in_its_range() -> None:
    model = build_model()
    randomizer = PhysicsRandomizer(model, DEFAULT_RANDOMIZATION)
    c = DEFAULT_RANDOMIZATION
    ranges = {f.name: getattr(c, f.name) for f in fields(c)}
    seen_latency = set()
    for seed in range(60):
        drawn = randomizer.sample(np.random.default_rng(seed))
        for key, value in drawn.items():
            lo, hi = ranges[_field_of(key)]
            assert lo <= value <= hi, (key, value)
        seen_latency.add(drawn["latency_ticks"])
        assert randomizer.errors.latency_ticks == drawn["latency_ticks"]
        assert randomizer.errors.bias is not None and len(randomizer.errors.bias) == 6
    assert seen_latency == {0.0, 1.0, 2.0}  # integers, both ends included
    assert {_field_of(k) for k in drawn} == set(c.active())  # every active range is drawn


def _field_of(key: str) -> str:
    """The range a drawn value comes from (``hole_shift_x_mm`` → ``hole_shift_mm``)."""
    for prefix in ("link_mass_scale", "servo_gain_scale"):
        if key.startswith(prefix + "_"):
            return prefix
    axis = re.fullmatch(r"(hole_shift|hole_tilt|ft_force_bias|ft_torque_bias)_[xyz]_(\w+)", key)
    return f"{axis[1]}_{axis[2]}" if axis else key


def test_randomization_off_leaves_the_model_and_the_episode_as_they_were() -> None:
    off = _env(PhysicsRandomizationConfig())
    assert off.randomizer is None
    nominal = arrays(build_model(off.scene))
    _, info = off.reset(seed=4)
    assert "randomization" not in info
    assert_same(arrays(off.model), nominal)
    # a randomized env restores the nominal model before each draw, and draws change it
    on = _env()
    on.reset(seed=4)
    assert on.model.pair_friction[0, 0] != nominal["pair_friction"][0, 0]
    assert on.randomizer is not None
    on.randomizer.restore()
    assert_same(arrays(on.model), nominal)


def test_the_tilt_turns_the_real_hole_and_the_observation_stays_in_the_nominal_frame() -> None:
    tilt = replace(PhysicsRandomizationConfig(), hole_tilt_deg=(6.0, 6.0))  # exactly 6°, 6°
    env, level = _env(tilt), _env(PhysicsRandomizationConfig())
    obs, info = env.reset(seed=3)
    obs_level, _ = level.reset(seed=3)
    assert info["randomization"] == {"hole_tilt_x_deg": 6.0, "hole_tilt_y_deg": 6.0}
    # the robot believes the nominal pose: the same start offset and orientation, a start
    # higher by what the tilt range can lift the face (clear of it: nothing touches yet)
    np.testing.assert_array_equal(obs[[0, 1, 3, 4, 5]], obs_level[[0, 1, 3, 4, 5]])
    assert env.start_height_mm > level.start_height_mm == 1.0
    raw = env.denormalize(obs)
    assert raw[2] == pytest.approx(env.start_height_mm, abs=1e-5)
    assert np.abs(raw[6:]).max() < 1e-4  # no contact at the start (float32 rounding)
    np.testing.assert_array_equal(env.hole_rot, level.hole_rot)
    mouth = env.model.site(names.HOLE_MOUTH_SITE).id
    np.testing.assert_allclose(env.true_rot, env.data.site_xmat[mouth].reshape(3, 3))
    angle = math.degrees(math.acos(float(env.true_rot[:, 2] @ level.hole_rot[:, 2])))
    expected = math.degrees(math.acos(math.cos(math.radians(6)) ** 2))  # x then y by 6°
    assert angle == pytest.approx(expected, abs=1e-6)
    np.testing.assert_allclose(env.true_mouth, level.mouth, atol=1e-12)  # about the mouth
    # the hole's own geoms turned with it: the bottom site is on the real axis
    bottom = env.data.site_xpos[env.model.site(names.HOLE_BOTTOM_SITE).id]
    along = env.to_true_hole(bottom)
    assert abs(along[0]) < 1e-9 and abs(along[1]) < 1e-9 and along[2] < 0


def test_a_latency_delays_the_motion_and_keeps_its_total() -> None:
    model = build_model(SceneConfig())
    data = mujoco.MjData(model)
    env = InsertionEnv()
    q = env.home(env.mouth + np.array([0.0, 0.0, 0.02]))
    controller = ComplianceController(model, data, ControlConfig())
    controller.reset(q, env.mouth + np.array([0.0, 0.0, 0.02]))
    controller.set_errors(latency_ticks=5)
    start = controller.nominal.copy()
    action = np.array([1e-3, 0.0, 0.0, 0.0, 0.0, 0.0])
    controller.step(action)
    np.testing.assert_allclose(controller.nominal - start, action * 20 / 25, atol=1e-15)
    controller.step(np.zeros(6))
    np.testing.assert_allclose(controller.nominal - start, action, atol=1e-15)
    with pytest.raises(ValueError, match="latency_ticks"):
        controller.set_errors(latency_ticks=25)


def test_a_sensor_bias_shows_in_the_reading_alike_in_either_tick_loop() -> None:
    bias = (0.5, -0.25, 1.0, 0.01, 0.02, -0.03)
    readings = {}
    for compiled in (True, False):
        for errors in (None, bias):
            env = InsertionEnv()
            env.controller.use_compiled = compiled
            env.reset(seed=1)
            env.controller.set_errors(bias=errors)
            env.step(np.zeros(6))
            readings[compiled, errors] = env.controller.wrench
    # the reading carries the bias (the force law reacts to it a little: 1e-4 N)
    np.testing.assert_allclose(readings[True, bias] - readings[True, None], bias, atol=1e-3)
    np.testing.assert_allclose(readings[True, bias], readings[False, bias], atol=1e-9)


def test_init_from_copies_the_weights_and_the_normalizer() -> None:
    cfg = override(default_train_config("insertion"), {"n_envs": 1, "seed": 3})
    source = init_source("bundled", "insertion")
    venv = make_vec_env(cfg, None)
    model = make_model(cfg.algo, venv, cfg.ppo, cfg.off_policy, cfg.seed, None)
    initialize_from(model, venv, source)
    shipped = type(model).load(source, device="cpu")
    stats = load_normalizer(source)
    np.testing.assert_array_equal(venv.obs_rms.mean, stats.obs_rms.mean)
    np.testing.assert_array_equal(venv.obs_rms.var, stats.obs_rms.var)
    obs = np.random.default_rng(0).uniform(-3, 3, (16, 12)).astype(np.float32)
    np.testing.assert_array_equal(
        model.predict(obs, deterministic=True)[0], shipped.predict(obs, deterministic=True)[0]
    )
    quieter = make_model(cfg.algo, venv, cfg.ppo, cfg.off_policy, cfg.seed, None)
    initialize_from(quieter, venv, source, log_std=-1.5)
    assert np.allclose(quieter.policy.log_std.detach().numpy(), -1.5)
    np.testing.assert_array_equal(  # the mean action is the source's still
        quieter.predict(obs, deterministic=True)[0], shipped.predict(obs, deterministic=True)[0]
    )
    venv.close()
    with pytest.raises(ValueError, match="init_log_std needs init_from"):
        override(cfg, {"init_log_std": -1.0}).validate()
    with pytest.raises(ValueError, match="init_from must be bundled"):
        init_source("no/such/run", "insertion")
    assert TrainConfig().init_from == ""


def test_the_flags_set_the_default_ranges_and_refuse_a_tilt_out_of_range() -> None:
    args = argparse.Namespace(randomize=True, tilt_range=10.0)
    changes = randomize_changes(args)
    assert changes["randomize.hole_tilt_deg"] == (-10.0, 10.0)
    assert changes["randomize.friction_scale"] == DEFAULT_RANDOMIZATION.friction_scale
    cfg = override(InsertionEnvConfig(), changes)
    assert cfg.randomize.hole_tilt_deg == (-10.0, 10.0)
    with pytest.raises(ValueError, match=r"--tilt-range must be degrees in \[0, 45\]"):
        randomize_changes(argparse.Namespace(randomize=False, tilt_range=60.0))
    with pytest.raises(ValueError, match=r"randomize\.latency_ticks must be whole ticks"):
        PhysicsRandomizer(build_model(), replace(DEFAULT_RANDOMIZATION, latency_ticks=(0.5, 1)))


def test_the_shipped_insertion_policy_passes_a_short_randomized_evaluation() -> None:
    spec = task("insertion")
    env = replace(spec.config_class(), randomize=DEFAULT_RANDOMIZATION)
    summary = evaluate(
        EvalConfig(task="insertion", policy="bundled", groups=1, trials=20, seed=31, env=env),
        progress=False,
    )
    assert summary["success_rate"] >= 0.9
    assert summary["sim_unstable_trials"] == 0


def test_a_clearance_draw_moves_every_wall_along_its_normal() -> None:
    scene = SceneConfig()
    model = build_model(scene)
    randomizer = PhysicsRandomizer(
        model, replace(PhysicsRandomizationConfig(), clearance_mm=(0.2, 0.2)), clearance_mm=1.0
    )
    assert randomizer.sample(np.random.default_rng(0)) == {"clearance_mm": 0.2}
    narrow = build_model(replace(scene, hole=replace(scene.hole, clearance_mm=0.2)))
    walls = [g for g in range(model.ngeom) if model.geom(g).name.startswith("hole_col")][:-1]
    # the walls stand where a hole built with 0.2 mm puts them (the model is written rounded)
    np.testing.assert_allclose(model.geom_pos[walls], narrow.geom_pos[walls], atol=1e-8)
    with pytest.raises(ValueError, match="needs the model's own clearance_mm"):
        PhysicsRandomizer(model, replace(PhysicsRandomizationConfig(), clearance_mm=(0.2, 0.5)))


def test_the_touch_off_measures_a_tilted_axis_and_the_episode_runs_in_it() -> None:
    ranges = replace(PhysicsRandomizationConfig(), hole_tilt_deg=(-8.0, 8.0))
    cfg = replace(paper_config("insertion", **{"task.touch_off": True}), randomize=ranges)
    env = InsertionEnv(cfg)
    obs, info = env.reset(seed=5)
    touch = info["touch_off"]
    assert touch["touched"] and touch["axis_error_deg"] < 0.1
    assert touch["time_s"] > 0 and info["setup_peak"][0] == touch["max_force_n"] > 0
    tilt = math.hypot(
        info["randomization"]["hole_tilt_x_deg"], info["randomization"]["hole_tilt_y_deg"]
    )
    assert touch["measured_tilt_deg"] == pytest.approx(tilt, abs=0.2)
    raw = env.denormalize(obs)
    assert np.abs(raw[3:6]).max() < 0.05  # the tool stands along the measured axis
    assert abs(raw[2] - 1.0) < 0.05  # the task's start height above the mouth, along it
    # the shipped policy, which never saw a tilt, inserts along the measured axis
    from peg_in_hole.agents.policies import make_policy

    policy = make_policy(task("insertion"), "bundled", env)
    successes = 0
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        policy.reset()
        done = False
        while not done:
            obs, _, terminated, truncated, step = env.step(policy.act(obs))
            done = terminated or truncated
        successes += step["is_success"]
    assert successes == 3
    with pytest.raises(ValueError, match="does not fit on the hole's"):
        InsertionEnv(
            replace(cfg, scene=replace(cfg.scene, hole=replace(cfg.scene.hole, wall_mm=15.0)))
        )


def test_the_search_touches_off_and_the_insertion_inherits_the_measured_axis() -> None:
    from peg_in_hole.envs.assembly import AssemblyEnv, AssemblyEnvConfig

    tilt = replace(PhysicsRandomizationConfig(), hole_tilt_deg=(-7.0, 7.0))
    env = AssemblyEnv(override(AssemblyEnvConfig(randomize=tilt), {"search.task.touch_off": True}))
    obs, info = env.reset(seed=2)
    touch = info["touch_off"]
    assert touch["touched"] and touch["axis_error_deg"] < 0.1
    search = env.search
    assert search.hole_rot is not search.nominal_rot
    watched = (search.monitor._ax, search.monitor._ay, search.monitor._az)
    np.testing.assert_allclose(watched, search.hole_rot[:, 2])  # the monitor's axis too
    raw = obs["features"][:12]
    assert np.abs(raw[3:6]).max() < 0.01  # the tool along the measured axis (normalized)
    assert info["setup_peak"][0] < 30.0  # the float takes the touches' impact
    env.insertion.take_over(search)  # what the hand-off does
    np.testing.assert_array_equal(env.insertion.hole_rot, search.hole_rot)
    np.testing.assert_array_equal(env.insertion.true_rot, search.true_rot)


def test_a_touch_off_from_the_truth_starts_where_the_measured_one_does() -> None:
    from peg_in_hole.envs.search import SearchEnv

    keys = {"task__touch_off": True, "randomize__hole_tilt_deg": (-10.0, 10.0)}
    measured, given = SearchEnv(**keys), SearchEnv(**keys, task__touch_off_from_truth=True)
    for seed in range(3):
        obs_m, info_m = measured.reset(seed=seed)
        obs_g, info_g = given.reset(seed=seed)
        assert info_g["touch_off"]["axis_error_deg"] < 1e-3  # the true axis, no touches
        assert info_g["touch_off"]["time_s"] < info_m["touch_off"]["time_s"] / 3
        angle = np.degrees(np.arccos(min(1.0, measured.hole_rot[:, 2] @ given.hole_rot[:, 2])))
        assert angle < 0.1  # the frame the measured touch-off finds
        np.testing.assert_allclose(obs_g["features"][:6], obs_m["features"][:6], atol=0.01)
    measured.close()
    given.close()
    with pytest.raises(ValueError, match=r"touch_off_from_truth needs task\.touch_off"):
        SearchEnv(paper_config("search", task__touch_off_from_truth=True))


def test_each_tasks_touch_off_is_one_config_for_its_tool_and_a_bad_one_names_its_key() -> None:
    from peg_in_hole.control.touchoff import TouchOffConfig
    from peg_in_hole.envs.search import SearchEnv, SearchTaskConfig

    assert InsertionTaskConfig().touch == TouchOffConfig()  # the rigid tool: 0.5 mm a step
    float_touch = SearchTaskConfig().touch  # the tool float: 8x the speed, from 1 mm, 100 ms moves
    assert (float_touch.descent_mm, float_touch.lift_mm) == (4.0, 1.0)
    assert float_touch.control.ticks_per_step == 20 and float_touch.touch_ticks == 5
    for env, key in ((InsertionEnv, "task.touch.descent_mm"), (SearchEnv, "task.touch.lift_mm")):
        with pytest.raises(ValueError, match=rf"^{re.escape(key)} must be a finite number > 0"):
            env(**{"task.touch_off": True, key: 0.0})


def test_the_robots_belief_of_where_the_hole_is_its_own_never_the_randomizers() -> None:
    from peg_in_hole.envs.search import SearchEnv

    def probe_at(**keys: object) -> tuple[float, float]:
        return InsertionEnv(**{"task.touch_off": True, **keys})._probe_at

    world = {"randomize.hole_shift_mm": (-2.0, 2.0)}  # the world's error: the robot never reads it
    assert probe_at(**world) == probe_at() != probe_at(**{"task.hole_tolerance_mm": 1.0})
    kept = {"task.observation": "force", "task.keep_to_offsets": True}
    for keys, box in (
        ({}, (20.3, 5.3)),
        (world, (20.3, 5.3)),
        ({"task.hole_tolerance_mm": 0.0}, (20.0, 5.0)),
    ):
        env = SearchEnv(**kept, **keys)
        np.testing.assert_allclose(env._box_m * 1e3, box)
        env.close()
    with pytest.raises(ValueError, match=r"^task\.hole_tolerance_mm must be"):
        InsertionEnv(**{"task.hole_tolerance_mm": -0.1})


def test_every_selection_evaluation_is_logged(tmp_path) -> None:
    from peg_in_hole.agents.selection import selection_history, steps_to_selection

    (tmp_path / "selection.jsonl").write_text(
        '{"num_timesteps": 5000, "wall_time_s": 10.0, "success_rate": 0.9}\n'
        '{"num_timesteps": 10000, "wall_time_s": 20.0, "success_rate": 0.98}\n'
        '{"num_timesteps": 15000, "wall_'  # a line cut short by a kill
    )
    assert len(selection_history(tmp_path)) == 2
    assert steps_to_selection(tmp_path, 0.98) == (10000, 20.0)
    assert steps_to_selection(tmp_path, 0.99) is None


def test_the_robust_policy_ships_by_name_and_its_file_is_in_the_cells_key() -> None:
    from peg_in_hole.agents.policies import ModelPolicy, make_policy
    from peg_in_hole.experiments.cells import Cell

    spec = task("insertion")
    env = InsertionEnv()
    policy = make_policy(spec, "robust", env)
    assert isinstance(policy, ModelPolicy)
    assert (
        spec.shipped_model("robust").is_file()
        and spec.shipped_model("robust") != spec.bundled_model
    )
    robust = Cell("r", None, "robust", task="insertion")
    assert robust.key != Cell("r", None, "bundled", task="insertion").key
    assert "robust" in spec.policies


def test_the_grid_figure_draws_every_axis(tmp_path) -> None:
    from peg_in_hole.experiments.grid import AXES, POLICIES, grid, grid_figure

    spec = grid(quick=True)
    assert len(spec.cells) == sum(len(v[1]) for v in AXES.values()) * len(POLICIES)
    rows = [{"label": c.label, "success": 0.5, "p95_peak_force_n": 10.0} for c in spec.cells]
    path = grid_figure(spec, rows, tmp_path)
    assert path.is_file() and path.stat().st_size > 10_000
