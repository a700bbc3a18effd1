"""The task registry: one table from task name to everything the rest of the package needs.

Training, evaluation, bundling, the experiment runner and the command line look a task up here
(``task("search")``, or ``task_of(env_config)`` for a config in hand); nothing outside this
module tells the tasks apart by their config's type. The Gymnasium ids registered on
``import peg_in_hole`` come from this table too.

A task's entry is data: its env and config classes, the built-in policy names it offers (the
policy adapters themselves live in :mod:`peg_in_hole.agents.policies`), where its shipped
policy lies, the training defaults it changes, and the fields it adds to the evaluation
protocol's per-trial record and summary.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium

from peg_in_hole.config import as_dict, flatten, override
from peg_in_hole.envs.assembly import AssemblyEnv, AssemblyEnvConfig
from peg_in_hole.envs.handoff import HandoffInsertionConfig, HandoffInsertionEnv
from peg_in_hole.envs.insertion import InsertionEnv, InsertionEnvConfig
from peg_in_hole.envs.scoring import (
    assembly_summary_fields,
    assembly_trial_fields,
    search_bundle_evaluations,
    search_summary_fields,
    search_trial_fields,
)
from peg_in_hole.envs.search import SearchEnv, SearchEnvConfig
from peg_in_hole.systems import DEFAULT_SYSTEM, SYSTEMS
from peg_in_hole.systems import system as get_system

POLICY_DIR = Path(__file__).resolve().parent.parent / "policies"
"""Package data: the shipped policies, one folder each (model.zip, vecnormalize.pkl, manifest)."""

TrialFields = Callable[[Sequence[Mapping[str, Any]]], dict[str, Any]]
"""A task's per-trial fields from the episode's step infos, in order."""
SummaryFields = Callable[[Sequence[Mapping[str, Any]], Any], dict[str, Any]]
"""A task's summary fields from its trials' records (``success`` plus the trial fields) and
the evaluated env config."""


def _no_fields(infos: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    return {}


def _no_summary(records: Sequence[Mapping[str, Any]], env: Any) -> dict[str, Any]:
    return {}


def _one_evaluation(env: Any) -> dict[str, dict[str, Any]]:
    return {"evaluation": {}}


@dataclass(frozen=True)
class TaskSpec:
    """One task: what builds it, which policies it offers, what it adds to the protocol."""

    name: str
    """Task name, as the command line spells it."""
    env_id: str
    """Registered Gymnasium id."""
    env_class: type[Any]
    """The Gymnasium env."""
    config_class: type[Any]
    """Its frozen config dataclass (all defaults: the task's nominal setting)."""
    policies: tuple[str, ...]
    """Built-in policy names (no file needed); anything else is a model file."""
    bundled: str
    """Folder of the shipped policy under :data:`POLICY_DIR`."""
    shipped: Mapping[str, str] = field(default_factory=dict)
    """Further shipped policies by name (``--policy NAME``): name → folder under
    :data:`POLICY_DIR` (the insertion's ``robust`` specialist, the search's ``small``)."""
    bundled_env: Mapping[str, Any] = field(default_factory=dict)
    """Env config keys the shipped policy runs with unless the user sets them (the search's
    shipped policy sees the U-Net's masks)."""
    train_overrides: Mapping[str, Any] = field(default_factory=dict)
    """Dotted TrainConfig keys of the task's training defaults, over ``TrainConfig(env=config_class())``."""
    run_prefix: str = ""
    """Prefix of the default training run folder name."""
    label_prefix: str = ""
    """Prefix of the figures' labels."""
    trial_fields: TrialFields = _no_fields
    """The task's own per-trial fields."""
    summary_fields: SummaryFields = _no_summary
    """The task's own summary fields."""
    bundle_evaluations: Callable[[Any], dict[str, dict[str, Any]]] = _one_evaluation
    """The evaluations a bundled model's manifest records: name → env keys (``evaluation``
    first, the one the model ships with)."""
    stages: tuple[str, ...] = ()
    """For a staged task: the tasks whose policies run its stages, in order (a policy
    ``A+B`` runs A in the first stage and B in the second)."""
    registered: bool = True
    """Registered with Gymnasium (an env that needs more than its config to be built is not)."""
    aliases: Mapping[str, tuple[str, str]] = field(default_factory=dict)
    """Policy names that stand for another task's policy: name → (task, policy)."""

    @property
    def bundled_model(self) -> Path:
        """The shipped model file."""
        return POLICY_DIR / self.bundled / "model.zip"

    def shipped_model(self, name: str) -> Path:
        """The model file of the shipped policy ``name`` (``bundled`` or one of ``shipped``)."""
        return (
            self.bundled_model
            if name == "bundled"
            else POLICY_DIR / self.shipped[name] / "model.zip"
        )


SHORT_EPISODES: dict[str, Any] = {
    "ppo.n_steps": 512,
    "ppo.batch_size": 64,
    "ppo.n_epochs": 10,
    "ppo.net_arch": (64, 64),
    "eval_every": 5_000,
    "checkpoint_every": 5_000,
}
"""Training defaults of tasks whose search episodes last a few steps: shorter rollouts, a
smaller network and more frequent model selection (the search; the unphased assembly)."""

TASKS: dict[str, TaskSpec] = {
    "insertion": TaskSpec(
        name="insertion",
        env_id="PegInHole-Insertion-v0",
        env_class=InsertionEnv,
        config_class=InsertionEnvConfig,
        policies=("bundled", "robust", "conditions", "zero", "scripted", "impedance"),
        bundled="insertion_ppo",
        # robust: the nominal policy fine-tuned on randomized cylinders; conditions: trained
        # from scratch across shapes, fits and materials behind the walk by feel
        shipped={"robust": "insertion_robust_ppo", "conditions": "insertion_conditions_ppo"},
        # The success completion term keeps Eq. 11 from paying more for hovering than for success.
        train_overrides={"env.reward.success_completion": True},
    ),
    "search": TaskSpec(
        name="search",
        env_id="PegInHole-Search-v0",
        env_class=SearchEnv,
        config_class=SearchEnvConfig,
        policies=("bundled", "small", "conditions", "spiral", "zero"),
        bundled="search_ppo",
        # small: the same task with a smaller extractor, the decision step within 0.1 ms
        # (deploy.md); conditions: trained under robust across shapes, materials and tilts
        shipped={"small": "search_small_ppo", "conditions": "search_conditions_ppo"},
        bundled_env={"task.masks": "unet"},
        # Eq. 4 otherwise pays more for hovering beside the mouth than for dropping in; search
        # episodes last a few steps (SHORT_EPISODES).
        train_overrides={
            "env.reward.success_completion": True,
            "timesteps": 100_000,
            **SHORT_EPISODES,
        },
        run_prefix="search_",
        label_prefix="search ",
        trial_fields=search_trial_fields,
        summary_fields=search_summary_fields,
        bundle_evaluations=search_bundle_evaluations,
    ),
    "assembly": TaskSpec(
        name="assembly",
        env_id="PegInHole-Assembly-v0",
        env_class=AssemblyEnv,
        config_class=AssemblyEnvConfig,
        policies=(
            "bundled",
            "spiral+impedance",
            "spiral+bundled",
            "bundled+impedance",
            "spiral+zero",
            "bundled+zero",
        ),
        bundled="",
        bundled_env={"search.task.masks": "unet"},
        # The unphased ablation: one policy on the whole assembly, the search's PPO settings.
        train_overrides={
            "env.search.reward.success_completion": True,
            "env.insertion.reward.success_completion": True,
            **SHORT_EPISODES,
        },
        run_prefix="assembly_",
        label_prefix="assembly ",
        trial_fields=assembly_trial_fields,
        summary_fields=assembly_summary_fields,
        stages=("search", "assembly-insertion"),
    ),
    "assembly-insertion": TaskSpec(
        name="assembly-insertion",
        env_id="PegInHole-AssemblyInsertion-v0",
        env_class=HandoffInsertionEnv,
        config_class=HandoffInsertionConfig,
        policies=("bundled", "nominal", "conditions", "zero", "scripted", "impedance"),
        bundled="assembly_insertion_ppo",
        shipped={"conditions": "insertion_conditions_ppo"},
        # The insertion policy trained on the nominal insertion scene, not on hand-offs.
        aliases={"nominal": ("insertion", "bundled")},
        bundled_env={"search.task.masks": "unet"},
        # Phased learning: the insertion skill from the hand-offs the shipped search makes with
        # the U-Net's masks, as it runs in the assembly.
        train_overrides={
            "env.insertion.reward.success_completion": True,
            "env.search.task.masks": "unet",
            "timesteps": 100_000,
        },
        run_prefix="assembly_insertion_",
        label_prefix="handed-over insertion ",
        registered=False,
    ),
}
"""Every task, by name."""

ENV_IDS = tuple(spec.env_id for spec in TASKS.values() if spec.registered)
"""The registered Gymnasium ids of the ``paper`` system (``-v0``)."""
SYSTEM_VERSIONS = {"paper": "v0", "robust": "v1"}
"""The Gymnasium version of each system's envs: a change of behaviour is a new version."""
ROBUST_ENV_IDS = tuple(i.replace("-v0", "-v1") for i in ENV_IDS)
"""The registered Gymnasium ids of the ``robust`` system (``-v1``, the tasks' defaults)."""


def task(name: str) -> TaskSpec:
    """The task called ``name``; an unknown name is refused with the valid ones."""
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"task must be one of {tuple(TASKS)}, got {name!r}") from None


def task_of(env_config: Any) -> TaskSpec:
    """The task whose env a config builds (the one place that looks at a config's type)."""
    for spec in TASKS.values():
        if type(env_config) is spec.config_class:
            return spec
    valid = ", ".join(s.config_class.__name__ for s in TASKS.values())
    raise ValueError(f"env must be one of {valid}, got {type(env_config).__name__}")


def system_config(
    name: str,
    system: str = DEFAULT_SYSTEM,
    changes: Mapping[str, Any] | None = None,
    bundled: bool = True,
) -> Any:
    """Task ``name``'s env config under ``system`` (:mod:`peg_in_hole.systems`): its skills'
    keys, then what the shipped policies run with (``bundled``), then ``changes`` (the
    scenario and the user's keys, which win)."""
    spec = task(name)
    keys = {**get_system(system).keys(spec.name), **(spec.bundled_env if bundled else {})}
    return override(spec.config_class(), {**keys, **(changes or {})})


def paper_config(name: str, **keys: Any) -> Any:
    """Task ``name``'s config under the ``paper`` system (what its ``-v0`` id builds), dotted
    ``keys`` (``__`` for ``.``) on top: the baseline a skill is measured against."""
    return system_config(name, "paper", _dotted(keys), bundled=False)


def system_of(env_config: Any) -> str:
    """The system whose method ``env_config`` runs: ``robust`` where it holds every one of that
    system's skills' keys, ``paper`` where it holds none of them, else ``custom: `` and the
    skills it holds (the scenario's keys count for neither)."""
    spec = task_of(env_config)
    flat = flatten(as_dict(env_config))
    skills = {s.name: keys for s in get_system("robust").skills if (keys := s.keys_in(spec.name))}
    held = [n for n, keys in skills.items() if all(_same(flat[k], v) for k, v in keys.items())]
    if len(held) == len(skills):
        return "robust"
    return "paper" if not held else "custom: " + ", ".join(held)


def shipped_policy(spec: TaskSpec, env_config: Any) -> str:
    """The policy ``bundled`` stands for in ``spec``'s task under the system ``env_config``
    runs (:attr:`~peg_in_hole.systems.System.policies`; a custom method: the task's own
    shipped policy)."""
    name = system_of(env_config)
    return get_system(name).policies.get(spec.name, "bundled") if name in SYSTEMS else "bundled"


def _dotted(keys: Mapping[str, Any]) -> dict[str, Any]:
    """Keyword arguments as dotted config keys (``task__touch_off`` → ``task.touch_off``)."""
    return {k.replace("__", "."): v for k, v in keys.items()}


def _same(a: Any, b: Any) -> bool:
    return bool(json.dumps(a, default=list) == json.dumps(b, default=list))


def step_seconds(env_config: Any) -> float:
    """One policy step of the config's env, s (a staged env's stages step at the same rate)."""
    control = getattr(env_config, "control", None)
    if control is None:
        control = env_config.insertion.control
    return float(control.step_s)


def default_rewards(env_config: Any) -> Any:
    """``env_config`` with its task's default reward config (a stage env's: each stage's), as
    evaluations score outcomes, not a training reward."""
    default = type(env_config)()
    if hasattr(env_config, "reward"):
        return replace(env_config, reward=default.reward)
    return replace(
        env_config,
        search=replace(env_config.search, reward=default.search.reward),
        insertion=replace(env_config.insertion, reward=default.insertion.reward),
    )


def register_envs() -> None:
    """Register every task's Gymnasium id (once).

    No ``max_episode_steps``: each env truncates itself at its own ``task.max_steps``, so
    ``gym.make(id, **{"task.max_steps": 50})`` runs 50 steps (a registered limit would cut
    every episode at the default whatever the config says).
    """
    for spec in TASKS.values():
        if not spec.registered:
            continue
        for system, version in SYSTEM_VERSIONS.items():
            env_id = spec.env_id.replace("-v0", f"-{version}")
            if env_id not in gymnasium.registry:
                gymnasium.register(
                    id=env_id,
                    entry_point=f"{__name__}:make_system_env",
                    kwargs={"task_name": spec.name, "system": system},
                )


def make_system_env(
    task_name: str,
    system: str,
    render_mode: str | None = None,
    config: Any = None,
    **overrides: Any,
) -> Any:
    """Task ``task_name``'s env under ``system`` (the ``-v0`` ids: ``paper``, the ``-v1`` ids:
    ``robust``): its config the system's skills with ``overrides`` (dotted keys, ``__`` for
    ``.``) on top; a whole ``config`` given instead is its own method."""
    changes = _dotted(overrides)
    if config is None:
        config = system_config(task_name, system, changes, bundled=False)
    elif changes:
        config = override(config, changes)
    return task(task_name).env_class(config, render_mode=render_mode)


__all__ = [
    "ENV_IDS",
    "POLICY_DIR",
    "ROBUST_ENV_IDS",
    "SYSTEM_VERSIONS",
    "TASKS",
    "TaskSpec",
    "default_rewards",
    "make_system_env",
    "paper_config",
    "register_envs",
    "shipped_policy",
    "step_seconds",
    "system_config",
    "system_of",
    "task",
    "task_of",
]
