"""The paper's learning loop (Algorithm 1) as a Stable-Baselines3 training run.

A run folder holds everything needed to trust and to resume it::

    config.json           TrainConfig, command line, seeds, git revision, package versions
    tb/                   TensorBoard logs
    monitor/              per-episode reward, length and success (SB3 VecMonitor CSV)
    last/                 the newest checkpoint: model.zip, vecnormalize.pkl, state.json (and an
                          off-policy run's replay_buffer.pkl)
    best/                 the best model on the selection seed: model.zip, vecnormalize.pkl, eval.json
    final/                the model when training ended
    selection.jsonl       every model-selection evaluation: steps trained, success, mean steps,
                          p95 peak force, return
    curves.png            the paper's Fig. 12: reward, steps and time per episode
    result.json           wall time, steps, the final selection score
    lock                  held while a process trains in the folder

Every file is written to a temporary name and renamed, so an interrupted run keeps its last
checkpoint whole; ``resume`` continues from it to the configured number of steps.
"""

from __future__ import annotations

import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from peg_in_hole.agents.algorithms import (
    ALGORITHMS,
    OffPolicyConfig,
    PPOConfig,
    make_model,
    model_class,
)
from peg_in_hole.agents.checkpoints import (
    checkpoint_state,
    init_source,
    initialize_from,
    load_normalizer,
    load_replay,
    save_checkpoint,
    save_policy,
    wall_so_far,
)
from peg_in_hole.agents.curves import write_curves
from peg_in_hole.agents.environments import TIME_LIMITS, StepLimitEnds, make_mixed_env, worker_envs
from peg_in_hole.agents.extractors import ExtractorConfig
from peg_in_hole.agents.selection import callbacks
from peg_in_hole.config import as_dict, derived, flatten, override
from peg_in_hole.control.tickloop import available, requested_loop
from peg_in_hole.envs.mixture import TrainingConditions
from peg_in_hole.envs.registry import TASKS, step_seconds, system_config, task, task_of
from peg_in_hole.io import read_json, write_json
from peg_in_hole.locks import locked
from peg_in_hole.provenance import provenance
from peg_in_hole.systems import DEFAULT_SYSTEM

DEFAULT_TASK = "insertion"
"""The task a bare ``TrainConfig()`` trains."""


def train_env(name: str, system: str = DEFAULT_SYSTEM) -> Any:
    """Task ``name``'s training env config under ``system``: the system's method with the
    registry's training overrides of the env on top."""
    spec = task(name)
    keys = {k[4:]: v for k, v in spec.train_overrides.items() if k.startswith("env.")}
    return system_config(name, system, keys, bundled=False)


@dataclass(frozen=True)
class TrainConfig:
    """One training run."""

    algo: str = "ppo"
    """ppo (the paper's method), sac, td3 or ddpg."""
    seed: int = 0
    """Seed of the networks and of the training environments (env i gets seed + i)."""
    timesteps: int = 300_000
    """Environment steps to train for (all environments together)."""
    n_envs: int = 2
    """Parallel environments, one subprocess each (1: in this process)."""
    env: Any = field(default_factory=lambda: train_env(DEFAULT_TASK))
    """The training environment's config, of a task of the registry (it picks the task)."""
    conditions: TrainingConditions = field(default_factory=TrainingConditions)
    """Parts and materials drawn per episode (training and model selection) beside ``env``."""
    time_feature: bool = False
    """The insertion's observation with 1 − k/max_steps appended (``make_env``'s), so a value
    can tell early from late in an episode; the trained policy is evaluated with it."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO hyperparameters."""
    off_policy: OffPolicyConfig = field(default_factory=OffPolicyConfig)
    """DDPG, SAC and TD3 hyperparameters."""
    extractor: ExtractorConfig = field(default_factory=ExtractorConfig)
    """Sizes of the search policy's features extractor (the search task only)."""
    normalize_obs: bool = True
    """Running observation normalization (VecNormalize), saved beside every checkpoint."""
    normalize_reward: bool = True
    """Running return normalization of the reward during training."""
    eval_every: int = 10_000
    """Environment steps between model-selection evaluations."""
    eval_episodes: int = 40
    """Episodes of each model-selection evaluation."""
    eval_seed: int = 900_000
    """First start seed of model selection; never used by the final evaluation."""
    checkpoint_every: int = 20_000
    """Environment steps between checkpoints."""
    init_from: str = ""
    """Start from a trained policy instead of from scratch (transfer learning): ``bundled``
    (the task's shipped policy), a run folder (its selected model, else its final one) or a
    model .zip; its weights and its observation and return normalizer are copied in."""
    init_log_std: float | None = None
    """With ``init_from``: the copied policy's log standard deviation restarts at this value on
    every action axis (PPO; fine-tuning a narrow skill with less exploration noise than the
    source ended with); None keeps the source's."""
    time_limit: str = "bootstrap"
    """What the learner makes of the env's step limit: ``bootstrap`` (SB3's handling of a
    truncation: the value target goes on past it) or ``terminal`` (the limit ends the task, so
    targets stop there; :class:`~peg_in_hole.agents.environments.StepLimitEnds`)."""
    torch_threads: int = 0
    """Threads of torch in the learner; 0 keeps torch's default (the shipped policy's setting).
    One is faster for the off-policy agents' many small updates beside env subprocesses."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        if self.algo not in ALGORITHMS:
            raise ValueError(f"algo must be one of {ALGORITHMS}, got {self.algo!r}")
        for name in ("timesteps", "n_envs", "eval_every", "eval_episodes", "checkpoint_every"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        self.extractor.validate()
        self.conditions.validate()
        if self.time_limit not in TIME_LIMITS:
            raise ValueError(f"time_limit must be one of {TIME_LIMITS}, got {self.time_limit!r}")
        if not isinstance(self.torch_threads, int) or self.torch_threads < 0:
            raise ValueError(f"torch_threads must be an integer >= 0, got {self.torch_threads!r}")
        for name in ("seed", "eval_seed"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        self.ppo.validate()
        self.off_policy.validate()
        if self.algo == "ppo" and self.ppo.batch_size > self.ppo.n_steps * self.n_envs:
            raise ValueError(
                f"ppo.batch_size ({self.ppo.batch_size}) must not exceed a rollout, ppo.n_steps "
                f"x n_envs ({self.ppo.n_steps} x {self.n_envs})"
            )
        if task_of(self.env).name != "insertion" and self.time_feature:  # no task: refused
            raise ValueError("time_feature is for the insertion task alone (its observation)")
        self.env.validate()  # its keys are named as in the env config (env.KEY here)
        if self.init_log_std is not None:
            if not self.init_from or self.algo != "ppo":
                raise ValueError("init_log_std needs init_from and algo ppo (or leave it null)")
            if not isinstance(self.init_log_std, (int, float)) or not -5 <= self.init_log_std <= 1:
                raise ValueError(
                    f"init_log_std must be a number in [-5, 1] or null, got {self.init_log_std!r}"
                )


def _make_env(cfg: TrainConfig) -> Any:
    task_of(cfg.env)  # refuse a config of no task here, not in a subprocess

    def build() -> Any:
        env = make_mixed_env(cfg.env, cfg.conditions, cfg.time_feature)
        return StepLimitEnds(env) if cfg.time_limit == "terminal" else env

    return build


def make_vec_env(cfg: TrainConfig, monitor_dir: Path | None) -> Any:
    """The training environments: subprocesses, episode monitor, normalization."""
    fns = [_make_env(cfg) for _ in range(cfg.n_envs)]
    venv: Any = worker_envs(fns)
    venv.seed(cfg.seed)
    filename = None
    if monitor_dir is not None:
        # One file per start or resume (SB3 overwrites an existing one), in name order.
        monitor_dir.mkdir(parents=True, exist_ok=True)
        earlier = len(list(monitor_dir.glob("*.monitor.csv")))
        filename = str(monitor_dir / ("train" if earlier == 0 else f"train_r{earlier:03d}"))
    venv = VecMonitor(venv, filename=filename, info_keywords=("is_success", "max_force_n"))
    # Dict observations (the search's masks + features): normalize the features, not the masks.
    keys = ["features"] if isinstance(venv.observation_space, spaces.Dict) else None
    return VecNormalize(
        venv,
        norm_obs=cfg.normalize_obs,
        norm_reward=cfg.normalize_reward,
        gamma=_gamma(cfg),
        norm_obs_keys=keys,
    )


def _gamma(cfg: TrainConfig) -> float:
    return cfg.ppo.gamma if cfg.algo == "ppo" else cfg.off_policy.gamma


def train(
    cfg: TrainConfig,
    out: str | Path,
    resume: bool = False,
    progress: bool = True,
    command: str | None = None,
) -> dict[str, Any]:
    """Train (or, with ``resume``, continue) into the run folder ``out``; returns the result.

    One process at a time trains in a folder (``out/lock``, :mod:`peg_in_hole.locks`). A
    resumed run continues the configuration its ``config.json`` records: only ``timesteps``
    may change (the run is extended), each resume is recorded there; any other change is
    refused. A run killed before its first checkpoint resumes from the start.
    """
    cfg.validate()
    if cfg.init_from and not resume:
        init_source(cfg.init_from, task_of(cfg.env).name)  # refused here, before the run folder
    out = Path(out)
    if not resume and (out / "config.json").is_file():
        raise ValueError(f"--out {out} already holds a run; pass --resume {out} or another --out")
    if resume and not (out / "config.json").is_file():
        raise ValueError(f"--resume {out}: no training run there (config.json is missing)")
    out.mkdir(parents=True, exist_ok=True)
    command = command or " ".join(sys.argv)
    with locked(out / "lock", f"run folder {out}"):
        if resume:
            _record_resume(cfg, out, command)
            if not (out / "last" / "model.zip").is_file():  # killed before its first checkpoint
                for partial in ("monitor", "tb", "best", "final"):
                    shutil.rmtree(out / partial, ignore_errors=True)
            record = None
        else:
            record = {
                "task": task_of(cfg.env).name,
                "config": as_dict(cfg),
                "command": command,
                # The training envs' steps: the C loop where built (the search halts per
                # tick and runs its steps in Python either way).
                "tick_loop": "compiled"
                if requested_loop() == "compiled" and available()
                else "python",
                **provenance(),
            }
        return _run(cfg, out, resume and (out / "last" / "model.zip").is_file(), progress, record)


def _record_resume(cfg: TrainConfig, out: Path, command: str) -> None:
    """Refuse a resume that changes the run's task or configuration (but for ``timesteps``),
    that asks for fewer steps than the run has trained, or whose checkpoint is unreadable;
    record the resume, or the refusal, in ``config.json``."""
    record = read_json(out / "config.json", "run record")
    entry: dict[str, Any] = {"timesteps": cfg.timesteps, "command": command}
    try:
        _check_resume(cfg, out, record)
    except ValueError as err:
        entry["refused"] = str(err)
        raise
    finally:
        if isinstance(record, dict):
            resumes = [*record.get("resumes", []), entry]
            write_json(out / "config.json", {**record, "resumes": resumes})


def _check_resume(cfg: TrainConfig, out: Path, record: Any) -> None:
    if not isinstance(record, dict):
        raise ValueError(f"run record {out / 'config.json'} must hold a JSON object")
    mine, theirs = task_of(cfg.env).name, record.get("task", DEFAULT_TASK)
    if mine != theirs:
        raise ValueError(
            f"--resume {out}: the run trains the {theirs} task, not the {mine} task; "
            f"resume it with: train {theirs} --resume {out}"
        )
    stored = flatten(as_dict(load_train_config(out / "config.json", {})))
    asked = flatten(as_dict(cfg))
    changed = [k for k, v in asked.items() if k != "timesteps" and stored.get(k, v) != v]
    if changed:
        raise ValueError(
            f"--resume {out}: the run was trained with other values of {', '.join(changed)}; "
            "a resumed run keeps its configuration (only --timesteps may change): start a new "
            "run with --out for another configuration"
        )
    if (out / "last" / "model.zip").is_file():
        done = checkpoint_state(out)["num_timesteps"]
        if cfg.timesteps < done:
            raise ValueError(
                f"--resume {out}: --timesteps {cfg.timesteps} is below the {done} steps the run "
                f"has trained; give at least {done}"
            )


def _run(
    cfg: TrainConfig, out: Path, resume: bool, progress: bool, record: dict[str, Any] | None
) -> dict[str, Any]:
    """Build the envs and the model, write ``record`` as the run's ``config.json`` (a new
    run: only once both are built, so a setting they refuse leaves no run behind), train."""
    last = out / "last"
    if cfg.torch_threads > 0:
        torch.set_num_threads(cfg.torch_threads)
    venv = make_vec_env(cfg, out / "monitor")
    try:
        model = _model(cfg, out, resume, venv)
    except BaseException:
        venv.close()  # its subprocesses too
        raise
    if record is not None:
        write_json(out / "config.json", record)
    prior = wall_so_far(out, resume)
    start = time.perf_counter()

    def clock() -> float:  # the run's training time so far, all segments, s
        return prior + time.perf_counter() - start

    remaining = cfg.timesteps - model.num_timesteps
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=callbacks(cfg, out, venv, progress, clock),
            reset_num_timesteps=not resume,
            tb_log_name=cfg.algo,
        )
    wall = clock()
    save_policy(model, venv, out / "final")
    save_checkpoint(
        model, venv, last, {"num_timesteps": int(model.num_timesteps), "wall_time_s": wall}
    )
    venv.close()
    write_curves(out, step_seconds(cfg.env))
    best_file = out / "best" / "eval.json"
    best = read_json(best_file, "selection record") if best_file.is_file() else None
    result = {
        "num_timesteps": int(model.num_timesteps),
        "wall_time_s": wall,
        "best_selection": best,
    }
    write_json(out / "result.json", result)
    return result


def _model(cfg: TrainConfig, out: Path, resume: bool, venv: Any) -> Any:
    """The run's model on ``venv``: its last checkpoint's (``resume``), else a new one."""
    last = out / "last"
    if resume:
        stats = load_normalizer(last / "model.zip")
        if stats is None:
            raise ValueError(f"--resume {out}: {last}/vecnormalize.pkl is missing")
        venv.obs_rms, venv.ret_rms = stats.obs_rms, stats.ret_rms
        model = model_class(cfg.algo).load(
            last / "model.zip", env=venv, device="cpu", tensorboard_log=str(out / "tb")
        )
        load_replay(model, last, checkpoint_state(out))
        return model
    model = make_model(
        cfg.algo, venv, cfg.ppo, cfg.off_policy, cfg.seed, str(out / "tb"), cfg.extractor
    )
    if cfg.init_from:
        source = init_source(cfg.init_from, task_of(cfg.env).name)
        initialize_from(model, venv, source, log_std=cfg.init_log_std)
    return model


def default_train_config(name: str, system: str = DEFAULT_SYSTEM) -> TrainConfig:
    """A task's training defaults under ``system``: its env with the registry's overrides."""
    env = system_config(name, system, bundled=False)
    return override(TrainConfig(env=env), task(name).train_overrides)


def load_train_config(
    path: str | Path | None, changes: dict[str, Any], task_name: str | None = None
) -> TrainConfig:
    """A TrainConfig from an optional JSON file, then ``changes`` (dotted keys) on top.

    The file holds dotted keys or nested objects, or is a run's ``config.json`` (whose
    ``task`` entry names its task: a ``task_name`` given as well must be the same one, else
    one clear error). Without either the task is :data:`DEFAULT_TASK`.
    """
    data: dict[str, Any] = {}
    if path is not None:
        data = read_json(path, "config file")
        if not isinstance(data, dict):
            raise ValueError(f"config file {path} must hold a JSON object of config keys")
        if "task" in data:
            recorded = str(data["task"])
            if task_name is not None and recorded != task_name:
                raise ValueError(
                    f"config file {path} is a {recorded} config (its task entry), not a "
                    f"{task_name} one: train {recorded} with it, or drop its task entry"
                )
            task_name = recorded
        if "config" in data and isinstance(data["config"], dict):
            data = data["config"]
    task_name = DEFAULT_TASK if task_name is None else task_name
    if task_name not in TASKS:
        raise ValueError(f"task must be one of {tuple(TASKS)}, got {task_name!r}")
    cfg = default_train_config(task_name)
    if data:  # a key another decides is recorded as it was, not set: the other sets it
        cfg = override(cfg, {k: v for k, v in flatten(data).items() if derived(k) is None})
    return override(cfg, changes)
