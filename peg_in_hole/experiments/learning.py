"""The paper's learning comparisons where they can differ: on the ``robust`` system's
insertion under domain randomization.

On the nominal task every learned row saturates (Table 4, Fig. 15: IQMs of 100%). Here the
same comparisons run on the insertion the default system hands over to, with ``--randomize``'s
default ranges (fit, friction, pose, F/T noise and bias), at the paper's training budget:

- ``reproduce fig15_robust``: PPO with the fuzzy reward against PPO with the traditional reward
  (w = 0.3/0.7), five training seeds each;
- ``reproduce table4_robust``: PPO, SAC, TD3 and DDPG, five seeds each, beside adaptive
  impedance and the PI force law alone.

Every learned cell trains with its algorithm's tuned keys (``experiments/tuned``, the same for
every algorithm's budget), 30,000 steps, model selection every 1,000, and is evaluated 5×50 on
the cells' evaluation seed in its own training env. Both report rliable's IQM with a 95%
interval and the probability of improvement over the reference row, and training curves with
seed bands (the runner's).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from peg_in_hole.agents.training import TrainConfig, train_env
from peg_in_hole.config import override
from peg_in_hole.experiments.cells import QUICK, Cell, Spec
from peg_in_hole.experiments.conditions import system_keys
from peg_in_hole.experiments.paper import FIG_15, TABLE_4
from peg_in_hole.sim.randomize import randomize_keys
from peg_in_hole.systems import DEFAULT_SYSTEM

SEEDS = (1, 2, 3, 4, 5)
"""Training seeds of every learned row of Tables 4 and 5 and Fig. 15, here and nominal."""
TIMESTEPS = 30_000
"""Environment steps of every learned cell of Tables 4 and 5 and Fig. 15: the paper's training
budget (u_max = 1,000 episodes of at most 30 steps, §4.3), the same for every algorithm."""
EVAL_EVERY = 1_000
"""Model selection's interval in those cells: the off-policy agents can learn the task and lose
it again between two evaluations 10,000 steps apart (TD3's standard configuration, in its tuning
study: a moving training success of 100%, both evaluations 0%; results/tuning/insertion_td3.md)."""
CHECKPOINT_EVERY = 5_000
"""Checkpoint interval of those cells (a killed cell resumes from its last)."""
SCENARIO: dict[str, Any] = randomize_keys()
"""The world every cell of this module meets: ``--randomize`` at its default ranges."""


def trained_cell(
    label: str,
    algo: str,
    seed: int,
    quick: bool,
    keys: dict[str, Any],
    env: Any,
    changes: dict[str, Any] | None = None,
) -> Cell:
    """A learned cell of the tables' protocol: ``algo`` with ``keys`` trained in ``env`` for
    :data:`TIMESTEPS`, selected every :data:`EVAL_EVERY` steps, evaluated 5×50."""
    cfg = override(
        TrainConfig(env=env),
        {
            **keys,
            "algo": algo,
            "seed": seed,
            "timesteps": TIMESTEPS,
            "eval_every": EVAL_EVERY,
            "checkpoint_every": CHECKPOINT_EVERY,
            "torch_threads": 1,
            # a buffer the run never fills learns as the 1M default does, and its checkpoints
            # (which keep it, for a resume) stay small
            **({} if algo == "ppo" else {"off_policy.buffer_size": TIMESTEPS}),
            **(QUICK if quick else {}),
            **(changes or {}),
        },
    )
    return Cell(label, cfg, groups=2 if quick else 5, trials=10 if quick else 50)


def trained(
    label: str,
    algo: str,
    seed: int,
    quick: bool,
    keys: dict[str, Any],
    changes: dict[str, Any] | None = None,
) -> Cell:
    """A learned cell on the default system's insertion under :data:`SCENARIO`."""
    env = override(train_env("insertion", DEFAULT_SYSTEM), SCENARIO)
    return trained_cell(label, algo, seed, quick, keys, env, changes)


def classical(label: str, policy: str, quick: bool) -> Cell:
    """An untrained row on the same insertion and scenario as :func:`trained`'s cells."""
    env = {**system_keys("insertion"), **SCENARIO}
    return Cell(
        label,
        None,
        policy=policy,
        groups=2 if quick else 5,
        trials=10 if quick else 50,
        env=tuple(sorted(env.items())),
    )


KeysOf = Callable[[str], dict[str, Any]]
"""An algorithm's training keys (``specs.tuned`` on the insertion: its tuned configuration)."""


def fig15_robust(keys_of: KeysOf, quick: bool = False) -> Spec:
    """Fig. 15 on the robust insertion: fuzzy against traditional reward, five seeds each."""
    keys = keys_of("ppo")
    traditional = {"env.reward.quality": "traditional"}
    cells = [trained("fuzzy reward", "ppo", s, quick, keys) for s in SEEDS] + [
        trained("traditional reward", "ppo", s, quick, keys, traditional) for s in SEEDS
    ]
    cells.append(classical("the PI force law alone (zero action)", "zero", quick))
    return Spec(
        "fig15_robust",
        "Fig. 15 on the robust insertion, randomized: fuzzy against traditional reward (PPO)",
        tuple(cells),
        FIG_15,
        reference="fuzzy reward",
    )


def table4_robust(keys_of: KeysOf, quick: bool = False) -> Spec:
    """Table 4 on the robust insertion: PPO, SAC, TD3 and DDPG, five seeds each, adaptive
    impedance and the PI force law alone."""
    cells = [
        trained(label, algo, s, quick, keys_of(algo))
        for label, algo in (("PPO", "ppo"), ("SAC", "sac"), ("TD3", "td3"), ("DDPG", "ddpg"))
        for s in SEEDS
    ]
    cells.append(classical("Adaptive impedance control", "impedance", quick))
    cells.append(classical("Force control alone (zero action)", "zero", quick))
    return Spec(
        "table4_robust",
        "Table 4 on the robust insertion, randomized: insertion success by algorithm",
        tuple(cells),
        {k: v[-1] for k, v in TABLE_4.items()},
    )
