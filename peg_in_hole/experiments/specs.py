"""The paper's results as runner specs: which cells make each table and the paper's numbers.

``peg-in-hole reproduce NAME`` runs ``SPECS[NAME]`` through :func:`~peg_in_hole.experiments.runner.reproduce`;
``quick`` shrinks every training and evaluation (the plumbing, not a result).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import optuna

from peg_in_hole.agents.spaces import LIBRARY_DEFAULTS, SPACES
from peg_in_hole.agents.training import default_train_config, train_env
from peg_in_hole.config import override
from peg_in_hole.experiments.ablation import ablation
from peg_in_hole.experiments.cells import Cell, Spec
from peg_in_hole.experiments.conditions import conditions
from peg_in_hole.experiments.grid import grid
from peg_in_hole.experiments.learning import (
    EVAL_EVERY,
    SEEDS,
    fig15_robust,
    table4_robust,
    trained_cell,
)
from peg_in_hole.experiments.paper import FIG_15, TABLE_4, TABLE_6
from peg_in_hole.experiments.robustness import ACCURATE, table8, table9, table10
from peg_in_hole.experiments.study_check import ddpg_study
from peg_in_hole.io import read_json

TUNED_DIR = Path(__file__).resolve().parent / "tuned"
"""The tuned configuration of each algorithm, ``TASK_ALGO.json`` (``peg-in-hole tune ...
--save-best``): every algorithm had the same budget of configurations and steps."""


def tuned(task_name: str, algo: str) -> dict[str, Any]:
    """The dotted ``TrainConfig`` keys of ``algo``'s tuned configuration on ``task_name``."""
    path = TUNED_DIR / f"{task_name}_{algo}.json"
    if not path.is_file():
        raise ValueError(
            f"no tuned configuration of {algo} on {task_name} ({path}); make it with "
            f"peg-in-hole tune {task_name} --algo {algo} --save-best {path}"
        )
    record = read_json(path, "tuned configuration")
    keys = record.get("keys") if isinstance(record, dict) else None
    if not isinstance(keys, dict):
        raise ValueError(f"tuned configuration {path} holds no 'keys' object of TrainConfig keys")
    return keys


def _insertion_tuned(algo: str) -> dict[str, Any]:
    return tuned("insertion", algo)


def standard(algo: str) -> dict[str, Any]:
    """The dotted ``TrainConfig`` keys of ``algo``'s standard configuration
    (:data:`~peg_in_hole.agents.spaces.LIBRARY_DEFAULTS`), as its tuning study trained it."""
    changes = SPACES[algo](optuna.trial.FixedTrial(LIBRARY_DEFAULTS[algo]))
    return {"n_envs": 1, "torch_threads": 1, **changes}


def _trained(
    label: str,
    algo: str,
    seed: int,
    quick: bool,
    changes: dict[str, Any] | None = None,
    keys: dict[str, Any] | None = None,
) -> Cell:
    """A learned cell on the ``paper`` system's insertion, the nominal task of the tables."""
    keys = tuned("insertion", algo) if keys is None else keys
    return trained_cell(label, algo, seed, quick, keys, train_env("insertion", "paper"), changes)


def table4(quick: bool = False) -> Spec:
    """Paper Table 4: insertion success of PPO, DDPG, SAC and TD3, each tuned on the same
    budget, five seeds each, and adaptive impedance control, 5×50 each.

    DDPG trains with the configuration ``reproduce ddpg_study`` chose on development seeds (its
    standard one); the configuration its tuning study chose on one seed's two evaluations is a
    row of its own, not in the paper, as is the standard configuration where DDPG's row is
    another (docs/baselines.md)."""
    cells = [
        _trained(label, algo, seed, quick)
        for label, algo in (("PPO", "ppo"), ("DDPG", "ddpg"))
        for seed in SEEDS
    ]
    record = read_json(TUNED_DIR / "insertion_ddpg.json", "tuned configuration")
    if "study_keys" in record:  # the study's own choice, replaced by ddpg_study's check
        label = f"DDPG, the study's own choice (trial {record['study_trial']})"
        cells += [_trained(label, "ddpg", s, quick, keys=record["study_keys"]) for s in SEEDS]
    ddpg = [
        _trained("DDPG, standard configuration", "ddpg", s, quick, keys=standard("ddpg"))
        for s in SEEDS
    ]
    if ddpg[0].key != cells[len(SEEDS)].key:  # the DDPG row is not the standard one already
        cells += ddpg
    cells += [
        _trained(label, algo, seed, quick)
        for label, algo in (("SAC", "sac"), ("TD3", "td3"))
        for seed in SEEDS
    ]
    cells.append(
        Cell(
            "Adaptive impedance control",
            None,
            policy="impedance",
            groups=2 if quick else 5,
            trials=10 if quick else 50,
        )
    )
    # Not in the paper: what the PI force law achieves with no policy at all, the floor every
    # learned row should clear.
    cells.append(
        Cell(
            "Force control alone (zero action)",
            None,
            policy="zero",
            groups=2 if quick else 5,
            trials=10 if quick else 50,
        )
    )
    return Spec(
        "table4",
        "Paper Table 4: insertion success by algorithm",
        tuple(cells),
        {k: v[-1] for k, v in TABLE_4.items()},
    )


def table5(quick: bool = False) -> Spec:
    """Paper Table 5: PPO (tuned) with the traditional reward at four (w1, w2) weightings,
    five seeds each."""
    paper = {
        "w1=0.2, w2=0.8": 0.902,
        "w1=0.15, w2=0.85": 0.708,
        "w1=0.4, w2=0.6": 0.874,
        "w1=0.3, w2=0.7": 0.990,
    }
    cells = []
    for label in paper:
        w1, w2 = (float(part.split("=")[1]) for part in label.split(", "))
        changes = {
            "env.reward.quality": "traditional",
            "env.reward.traditional.w1": w1,
            "env.reward.traditional.w2": w2,
        }
        cells += [_trained(label, "ppo", seed, quick, changes) for seed in SEEDS]
    return Spec(
        "table5",
        "Paper Table 5: traditional reward, weight sensitivity",
        tuple(cells),
        paper,
        reference="w1=0.3, w2=0.7",  # the weighting the paper chose (its best, 99.0%)
    )


def fig15(quick: bool = False) -> Spec:
    """Paper Fig. 15: PPO (tuned) with the fuzzy reward against PPO with the traditional
    reward, five seeds each (the fuzzy row's cells are Table 4's PPO row)."""
    cells = [_trained("fuzzy reward", "ppo", seed, quick) for seed in SEEDS] + [
        _trained("traditional reward", "ppo", seed, quick, {"env.reward.quality": "traditional"})
        for seed in SEEDS
    ]
    # The success rates the paper reports for this ablation are in its Table 11.
    return Spec(
        "fig15",
        "Paper Fig. 15 / Table 11: fuzzy vs traditional reward (PPO)",
        tuple(cells),
        FIG_15,
        reference="fuzzy reward",
    )


SEARCH_TIMESTEPS = 20_000
"""Environment steps of every search cell of Table 11's top rows: the paper's training budget
of u_max = 1,000 episodes (§4.3 gives it with the insertion's 30-step limit; the search's own
budget is not stated) at the search's limit of 20 steps an episode, the same for every
observation mode. The first protocol's cells had 100,000."""


def table11(quick: bool = False) -> Spec:
    """Paper Table 11, top rows: the search policy trained and evaluated per observation mode.

    The paper's force–position row is its full method; ours adds the two camera views
    (tri-modal, the method of §4.1), whose paper figure is Table 3's 100%. Three seeds a row.
    """
    paper = {"tri-modal": 1.0, "force-position": 1.0, "position": 0.744, "force": 0.637}
    budget = {
        "timesteps": 6_000,
        "eval_every": 2_000,
        "eval_episodes": 10,
        "checkpoint_every": 2_000,
    }
    cells = []
    for mode in paper:
        for seed in PHASED_SEEDS:
            changes = {
                "seed": seed,
                "timesteps": SEARCH_TIMESTEPS,
                "eval_every": EVAL_EVERY,
                "n_envs": 1,  # one core a cell, as every cell of Tables 4 and 5
                "torch_threads": 1,
                "env.task.observation": mode,
                **(budget if quick else {}),
            }
            cfg = override(default_train_config("search", "paper"), changes)
            cells.append(Cell(mode, cfg, groups=2 if quick else 5, trials=10 if quick else 50))
    rows, paper_rows = phased_rows(quick)
    return Spec(
        "table11",
        "Paper Table 11: search by observation mode; phased against unphased learning",
        tuple(cells) + rows,
        {**paper, **paper_rows},
        reference="phased learning (assembly)",
    )


PHASED_SEEDS = (1, 2, 3)
"""Seeds of each arm of the phased/unphased comparison."""
PHASED_BUDGET = {"search": 10_000, "assembly-insertion": 15_000}
"""Environment steps of phased learning's two skills; the unphased policy gets their sum."""


def phased_rows(quick: bool = False) -> tuple[tuple[Cell, ...], dict[str, float]]:
    """Table 11's bottom rows: phased learning (a search skill, then an insertion skill trained
    on the hand-offs that very search skill makes, run as one staged policy) against unphased
    learning (one PPO policy on ``PegInHole-Assembly-v0`` from scratch with the two skills'
    steps together), three seeds each, every cell on the simulator's masks; the assembly rows
    are evaluated 5x50 on the whole assembly, each skill alone 1x50. The budget (10k + 15k
    steps against 25k) is cut from the shipped skills' (100k + 100k) to fit this machine's two
    cores: both arms get the same steps."""
    groups, trials = (2, 10) if quick else (5, 50)
    scale = 0.2 if quick else 1.0
    small = {"eval_every": 1_000, "eval_episodes": 10, "checkpoint_every": 1_000} if quick else {}
    total = int(scale * sum(PHASED_BUDGET.values()))
    masks = {"env.search.task.masks": "ground-truth"}
    cells: list[Cell] = []
    for seed in PHASED_SEEDS:
        common = {"seed": seed, "torch_threads": 1, **small}
        search = override(
            default_train_config("search", "paper"),
            {"timesteps": int(scale * PHASED_BUDGET["search"]), "eval_every": 2_500, **common},
        )
        # Each skill alone: one group of 50 (the rows compared are the assemblies').
        search_cell = Cell("phased: search skill", search, groups=1, trials=trials)
        insertion = override(
            default_train_config("assembly-insertion", "paper"),
            {
                **masks,
                "timesteps": int(scale * PHASED_BUDGET["assembly-insertion"]),
                "eval_every": 5_000,
                "checkpoint_every": 5_000,
                "env.search_policy": f"cell:{search_cell.key}",
                **common,  # --quick's shorter selection and checkpoint intervals win
            },
        )
        insertion_cell = Cell("phased: insertion skill", insertion, groups=1, trials=trials)
        staged = Cell(
            "phased learning (assembly)",
            None,
            policy=f"cell:{search_cell.key}+cell:{insertion_cell.key}",
            groups=groups,
            trials=trials,
            task="assembly",
        )
        whole = override(
            default_train_config("assembly", "paper"), {**common, **masks, "timesteps": total}
        )
        unphased = Cell("unphased learning (assembly)", whole, groups=groups, trials=trials)
        cells += [search_cell, insertion_cell, staged, unphased]  # each seed's arms together
    paper = {"phased learning (assembly)": 0.956, "unphased learning (assembly)": 0.913}
    return tuple(cells), paper


def phased(quick: bool = False) -> Spec:
    """Table 11's bottom rows alone (their cells are table11's too)."""
    rows, paper = phased_rows(quick)
    return Spec(
        "phased",
        "Paper Table 11 (bottom rows): phased against unphased learning",
        rows,
        paper,
        reference="phased learning (assembly)",
    )


def table6(quick: bool = False) -> Spec:
    """Paper Table 6: the whole assembly, 5x50: the shipped phased policies (the search on the
    U-Net's masks), the search with the insertion policy of the nominal insertion scene (not
    trained on hand-offs), and the classical pipeline (spiral search with the 200 steps it
    needs, then adaptive impedance); the shipped policies and the classical pipeline again with
    :data:`~peg_in_hole.experiments.robustness.ACCURATE` contacts."""
    groups, trials = (2, 10) if quick else (5, 50)
    unet = (("search.task.masks", "unet"),)
    spiral = (("search.task.max_steps", 200),)
    accurate = tuple(ACCURATE.items())
    cells = (
        Cell("PPO, phased (shipped)", None, "bundled", groups, trials, task="assembly", env=unet),
        Cell(
            "PPO search + nominal insertion policy",
            None,
            "bundled+nominal",
            groups,
            trials,
            task="assembly",
            env=unet,
        ),
        Cell(
            "Spiral search + adaptive impedance",
            None,
            "spiral+impedance",
            groups,
            trials,
            task="assembly",
            env=spiral,
        ),
        Cell(
            "PPO, phased (shipped), contacts to 1e-10 m, yield at the halt",
            None,
            "bundled",
            groups,
            trials,
            task="assembly",
            env=tuple(sorted((*unet, *accurate))),
        ),
        Cell(
            "Spiral search + adaptive impedance, contacts to 1e-10 m, yield at the halt",
            None,
            "spiral+impedance",
            groups,
            trials,
            task="assembly",
            env=tuple(sorted((*spiral, *accurate))),
        ),
    )
    return Spec(
        "table6",
        "Paper Table 6: the whole assembly (search, hand-off, insertion)",
        cells,
        {"PPO, phased (shipped)": TABLE_6["insertion_success"][-1]},
    )


def _fig15_robust(quick: bool = False) -> Spec:
    return fig15_robust(_insertion_tuned, quick)


def _table4_robust(quick: bool = False) -> Spec:
    return table4_robust(_insertion_tuned, quick)


def _ddpg_study(quick: bool = False) -> Spec:
    record = read_json(TUNED_DIR / "insertion_ddpg.json", "tuned configuration")
    return ddpg_study(record.get("study_keys", record["keys"]), _trained, quick)


SPECS: dict[str, Callable[[bool], Spec]] = {
    "table4": table4,
    "table5": table5,
    "fig15": fig15,
    "table6": table6,
    "table11": table11,
    "phased": phased,
    "table8": table8,
    "table9": table9,
    "table10": table10,
    "grid": grid,
    "conditions": conditions,
    "ablation": ablation,
    "fig15_robust": _fig15_robust,
    "table4_robust": _table4_robust,
    "ddpg_study": _ddpg_study,
}
"""The paper results ``peg-in-hole reproduce`` knows."""
