"""Training across conditions: the mixture env draws a part and material per episode from the
reset's seed, and a training config names them."""

from __future__ import annotations

import numpy as np
import pytest

from peg_in_hole.agents.environments import make_env, make_mixed_env
from peg_in_hole.agents.training import load_train_config
from peg_in_hole.envs.insertion import InsertionEnvConfig
from peg_in_hole.envs.mixture import ConditionMixture, TrainingConditions

ALL = TrainingConditions(("cylinder", "square", "triangle"), ("aluminium_6061", "nylon"))


def test_the_conditions_are_every_shape_with_every_material() -> None:
    configs = ALL.configs(InsertionEnvConfig())
    pairs = [(c.scene.peg.shape, c.scene.contact.material) for c in configs]
    assert pairs == [(s, m) for s in ALL.shapes for m in ALL.materials]
    assert TrainingConditions().configs(InsertionEnvConfig()) == [InsertionEnvConfig()]
    assert not TrainingConditions().mixed and ALL.mixed


def test_no_conditions_is_the_plain_env() -> None:
    env = make_mixed_env(InsertionEnvConfig(), TrainingConditions())
    assert not isinstance(env, ConditionMixture)
    env.close()


def test_a_seeded_reset_draws_the_same_condition_and_episode() -> None:
    env = make_mixed_env(InsertionEnvConfig(), ALL)
    drawn = []
    for seed in range(8):
        obs, info = env.reset(seed=seed)
        drawn.append(info["condition"])
        assert (
            env.current.config.scene.peg.shape
            == ALL.configs(InsertionEnvConfig())[info["condition"]].scene.peg.shape
        )
        again, info_again = env.reset(seed=seed)
        assert info_again["condition"] == info["condition"]
        np.testing.assert_array_equal(obs, again)
    assert len(set(drawn)) > 2  # the seeds spread over the conditions
    obs, *_ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert env.observation_space.contains(obs)
    assert env.controller is env.current.controller  # the protocol reads through the mixture
    env.close()


def test_a_mixture_whose_conditions_differ_in_spaces_is_refused() -> None:
    def build(config: object) -> object:
        env = make_env(config)
        if config is not first:
            env.action_space = type(env.action_space)(-2.0, 2.0, shape=(7,))
        return env

    first, second = ALL.configs(InsertionEnvConfig())[:2]
    env = ConditionMixture([first, second], build)
    seed = next(s for s in range(50) if np.random.default_rng(s).integers(2) == 1)
    with pytest.raises(ValueError, match="another action_space than the first"):
        env.reset(seed=seed)
    env.close()


def test_the_training_config_takes_conditions_from_set_and_refuses_a_wrong_one() -> None:
    cfg = load_train_config(
        None, {"conditions.shapes": '["square", "triangle"]'}, task_name="insertion"
    )
    assert cfg.conditions.shapes == ("square", "triangle") and cfg.conditions.materials == ()
    cfg.validate()
    bad = load_train_config(None, {"conditions.materials": '["wood"]'}, task_name="insertion")
    with pytest.raises(ValueError, match=r"conditions\.materials entries must be among"):
        bad.validate()
