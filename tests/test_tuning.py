"""The Optuna tuning loop on a tiny budget: every trial trained and scored, a study that resumes."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import optuna
import pytest

from peg_in_hole.agents.amend import amend
from peg_in_hole.agents.study import TUNING_EVAL_SEED, TUNING_SEED_BASE, TuneConfig, trial_config
from peg_in_hole.agents.tuning import (
    LIBRARY_DEFAULTS,
    OBJECTIVE,
    SPACES,
    format_study,
    rank,
    run_scores,
    training_peak,
    tune,
)
from peg_in_hole.experiments.learning import SEEDS, TIMESTEPS
from peg_in_hole.experiments.specs import table4

TINY = {"n_envs": 1, "torch_threads": 1, "ppo.n_steps": 64, "ppo.batch_size": 32}


def test_a_tiny_study_trains_scores_and_resumes(tmp_path: Path) -> None:
    cfg = TuneConfig(
        algo="ppo", trials=2, timesteps=64, eval_episodes=2, base=TINY, library_trial=False
    )
    report = tune(cfg, tmp_path)
    assert [t["state"] for t in report["all"]] == ["COMPLETE", "COMPLETE"]
    for t in report["all"]:
        run = tmp_path / f"trial_{t['number']:03d}"
        config = json.loads((run / "config.json").read_text())["config"]
        assert config["seed"] == TUNING_SEED_BASE + t["number"]  # never a table's seed
        assert config["eval_seed"] == TUNING_EVAL_SEED
        assert config["timesteps"] == 64
        assert 0.0 <= t["success"] <= 1.0
        assert t["changes"]["ppo.n_steps"] in (256, 512, 1024, 2048)
    assert report["best"]["success"] == max(t["success"] for t in report["all"])
    assert json.loads((tmp_path / "tuning.json").read_text())["best"] == report["best"]
    table = format_study(report, "peg-in-hole tune insertion")
    assert table.count("(chosen)") == 1 and table.count("| sampled |") == 2
    # a larger budget resumes the same study: the two finished trials stay, one more runs
    more = tune(TuneConfig(**{**cfg.__dict__, "trials": 3}), tmp_path)
    assert len(more["all"]) == 3
    assert more["all"][:2] == report["all"]
    # the resumed sampler draws a new configuration, not the study's first one again
    assert more["all"][2]["params"] not in [t["params"] for t in report["all"]]


def test_every_algorithm_has_a_search_space_of_train_config_keys() -> None:
    import optuna

    for algo, space in SPACES.items():
        trial = optuna.trial.FixedTrial(
            {
                "learning_rate": 3e-4,
                "n_steps": 256,
                "batch_size": 64,
                "gamma": 0.99,
                "gae_lambda": 0.95,
                "ent_coef": 1e-3,
                "net_arch": "64x64",
                "log_std_init": -1.0,
                "normalize_reward": False,
                "tau": 0.005,
                "learning_starts": 1000,
                "train_freq": 4,
                "action_noise_std": 0.2,
            }
        )
        changes = space(trial)
        cfg = trial_config(TuneConfig(algo=algo, timesteps=1000), 3, changes)
        cfg.validate()
        assert cfg.algo == algo and cfg.seed == TUNING_SEED_BASE + 3
        assert cfg.normalize_reward is False


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("algo", "a2c", "algo must be one of"),
        ("trials", 0, "trials must be"),
        ("task", "x", "task"),
    ],
)
def test_bad_tuning_options_get_one_clear_line(field: str, value: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        TuneConfig(**{field: value}).validate()  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["tune", "insertion", "--trials", "0"], "trials must be an integer >= 1"),
        (["reproduce", "table4", "--backend", "dask"], "--backend must be one of"),
        (["reproduce", "table4", "--address", "auto"], "--address names a Ray cluster"),
    ],
)
def test_bad_tune_and_backend_flags_get_one_line_and_exit_2(
    args: list[str], named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from peg_in_hole.cli import main

    assert main([*args, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and named in err[0]


def test_a_trial_scores_its_best_selection_and_an_older_study_is_rescored(tmp_path: Path) -> None:
    import optuna
    from optuna.distributions import CategoricalDistribution

    log = [
        {"num_timesteps": 10, "wall_time_s": 1.0, "success_rate": 0.5},
        {"num_timesteps": 20, "wall_time_s": 2.0, "success_rate": 0.5},
        {"num_timesteps": 30, "wall_time_s": 3.0, "success_rate": 0.0},
    ]
    run = tmp_path / "trial_000"
    run.mkdir()
    lines = [json.dumps(row) for row in log]
    (run / "selection.jsonl").write_text("\n".join(lines) + '\n{"num_tim')  # a cut last line
    assert run_scores(run) == {"success": 0.5, "selected_at": 10.0, "final_success": 0.0}
    # a study of the first objective: trial 0 scored on its last evaluation, trial 1 killed
    legacy = optuna.create_study(
        study_name="insertion_ppo", storage=f"sqlite:///{tmp_path / 'study.db'}"
    )
    space = {"gamma": CategoricalDistribution([0.95, 0.99])}
    held = tmp_path / "trial_002"  # the same best score, kept to its last evaluation
    held.mkdir()
    (held / "selection.jsonl").write_text(
        "\n".join(json.dumps({**row, "success_rate": 0.5}) for row in log) + "\n"
    )
    for value, state in ((0.0, "COMPLETE"), (None, "FAIL"), (0.5, "COMPLETE")):
        legacy.add_trial(
            optuna.trial.create_trial(
                params={"gamma": 0.99},
                distributions=space,
                value=value,
                state=optuna.trial.TrialState[state],
                user_attrs={"wall_s": 5.0, "changes": {"ppo.gamma": 0.99}},
            )
        )
    report = tune(
        TuneConfig(algo="ppo", trials=2, timesteps=64, base=TINY, library_trial=False), tmp_path
    )
    first, killed, kept = report["all"]
    assert (first["number"], first["state"], first["success"]) == (0, "COMPLETE", 0.5)
    assert (first["final_success"], first["selected_at"], first["wall_s"]) == (0.0, 10.0, 5.0)
    assert (killed["number"], killed["state"]) == (1, "FAIL")
    assert (kept["success"], kept["final_success"]) == (0.5, 0.5)
    assert report["best"]["number"] == 2  # equal scores: the one that kept it
    names = optuna.get_all_study_names(f"sqlite:///{tmp_path / 'study.db'}")
    assert sorted(names) == ["insertion_ppo", f"insertion_ppo_{OBJECTIVE}"]  # the old one kept


def test_every_study_also_runs_its_algorithm_s_standard_configuration_once(tmp_path: Path) -> None:
    base = {"n_envs": 1, "torch_threads": 1, "off_policy.buffer_size": 1000}
    cfg = TuneConfig(algo="sac", trials=1, timesteps=64, eval_episodes=2, base=base)
    report = tune(cfg, tmp_path)
    first, sampled = report["all"]
    assert first["library_defaults"] and not sampled["library_defaults"]
    assert first["params"] == LIBRARY_DEFAULTS["sac"]
    assert first["changes"]["off_policy.learning_starts"] == 5000
    assert tune(cfg, tmp_path)["all"] == report["all"]  # a resume runs it no second time


def test_a_run_s_training_peak_is_its_best_moving_success(tmp_path: Path) -> None:
    monitor = tmp_path / "monitor"
    monitor.mkdir()
    rows = [(1.0, 30, 0), (5.0, 9, 1), (5.0, 8, 1), (1.0, 30, 0)] + [(1.0, 30, 0)] * 200
    lines = ['#{"t_start": 0}', "r,l,t,is_success"]
    lines += [f"{r},{n},{k}.0,{'True' if s else 'False'}" for k, (r, n, s) in enumerate(rows)]
    (monitor / "train.monitor.csv").write_text("\n".join(lines) + "\n")
    assert training_peak(tmp_path) == pytest.approx(2 / 100)  # two successes in the best window
    assert training_peak(tmp_path / "nothing") == 0.0


def test_an_amended_chosen_trial_trains_on_its_seed_and_replaces_it_only_if_it_ranks_higher(
    tmp_path: Path,
) -> None:
    cfg = TuneConfig(
        algo="ppo", trials=1, timesteps=64, eval_episodes=2, base=TINY, library_trial=False
    )
    report = tune(cfg, tmp_path)
    chosen = report["best"]
    amended = amend(cfg, tmp_path, report, {"time_feature": True})
    run = tmp_path / f"trial_{chosen['number']:03d}_amended"
    config = json.loads((run / "config.json").read_text())["config"]
    assert config["seed"] == TUNING_SEED_BASE + chosen["number"]  # the chosen trial's seed
    assert config["timesteps"] == 64 and config["time_feature"] is True
    assert config["ppo"]["n_steps"] == chosen["changes"]["ppo.n_steps"]  # its settings kept
    entry = amended["all"][-1]
    assert entry["amended"] == {"time_feature": True}
    assert entry["success"] == run_scores(run)["success"]
    higher = rank(entry) > rank(chosen)
    assert amended["amendment"]["kept"] is higher
    assert amended["best"] == (entry if higher else chosen)  # a tie keeps the search's choice
    assert "chosen, amended: `time_feature=True`" in format_study(amended, "tune")
    # again: the finished run is read back, not trained a second time
    stamp = (run / "result.json").stat().st_mtime_ns
    assert amend(cfg, tmp_path, report, {"time_feature": True}) == amended
    assert (run / "result.json").stat().st_mtime_ns == stamp
    with pytest.raises(ValueError, match="at least one KEY=VALUE"):
        amend(cfg, tmp_path, report, {})


def test_table4_s_ddpg_row_trains_what_its_study_s_standard_trial_trained() -> None:
    # ddpg_study's check chose the standard configuration over the study's own choice
    spec = table4()
    cells = [c for c in spec.cells if c.label == "DDPG"]
    assert [c.train.seed for c in cells] == list(SEEDS)
    own = [c for c in spec.cells if c.label == "DDPG, the study's own choice (trial 9)"]
    assert len(own) == len(SEEDS) and own[0].train.off_policy.learning_starts == 100
    assert not any(c.label == "DDPG, standard configuration" for c in spec.cells)
    base = {"n_envs": 1, "torch_threads": 1}
    changes = SPACES["ddpg"](optuna.trial.FixedTrial(LIBRARY_DEFAULTS["ddpg"]))
    study = trial_config(TuneConfig(system="paper", algo="ddpg", base=base), 10, changes)
    for cell in cells:
        # the table's budget and a buffer of its size; every other setting the study's
        assert cell.train.off_policy == replace(study.off_policy, buffer_size=TIMESTEPS)
        assert cell.train.normalize_reward is study.normalize_reward is False
        assert cell.train.env == study.env and cell.train.n_envs == 1
