"""What two checkpoints' critics say along one successful insertion (issue 16).

An off-policy run that learned the task and then lost it: its critic before (``BEFORE``, a
folder with ``model.zip`` and ``vecnormalize.pkl``) and after (``AFTER``). From each of three
starts (seeds 7000-7002, none a table's) the earlier policy inserts; at every step the script
prints the depth, both actors' Δz (−1 descends at the 0.8 mm limit, +1 lifts) and the first
critic's Q of both actions under both critics. A critic that ranks the later actor's lift above
the descent that succeeds two steps on, at a value above any return an episode can earn, has
unlearned the task in its values before its actor follows.

    python benchmarks/offpolicy_critic.py td3 runs/timelimit/td3_t12_terminal/best \
        runs/timelimit/td3_t12_terminal_at10k
"""

from __future__ import annotations

import argparse
import pickle
from typing import Any

import numpy as np
import torch

from peg_in_hole.agents.algorithms import model_class
from peg_in_hole.agents.training import default_train_config
from peg_in_hole.envs.insertion import InsertionEnv


def load(algo: str, folder: str) -> tuple[Any, Any]:
    model = model_class(algo).load(f"{folder}/model.zip", device="cpu")
    with open(f"{folder}/vecnormalize.pkl", "rb") as f:
        return model, pickle.load(f)


def normalized(vn: Any, obs: np.ndarray) -> np.ndarray:
    z = (obs - vn.obs_rms.mean) / np.sqrt(vn.obs_rms.var + vn.epsilon)
    clipped: np.ndarray = np.clip(z, -vn.clip_obs, vn.clip_obs).astype(np.float32)
    return clipped


def q_value(model: Any, vn: Any, obs: np.ndarray, action: np.ndarray) -> float:
    with torch.no_grad():
        o = torch.as_tensor(normalized(vn, obs))[None]
        a = torch.as_tensor(action, dtype=torch.float32)[None]
        return float(model.critic.q_networks[0](torch.cat([o, a], 1)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("algo", choices=("td3", "ddpg", "sac"))
    parser.add_argument("before")
    parser.add_argument("after")
    args = parser.parse_args()
    before, after = load(args.algo, args.before), load(args.algo, args.after)
    env = InsertionEnv(default_train_config("insertion").env)  # the training reward
    for seed in (7000, 7001, 7002):
        obs, _ = env.reset(seed=seed)
        print(
            f"start {seed}: step, depth mm, Δz before/after, Q_before(a_b, a_a), Q_after(a_b, a_a)"
        )
        ret, done, k = 0.0, False, 0
        while not done:
            a_b = before[0].predict(normalized(before[1], obs)[None], deterministic=True)[0][0]
            a_a = after[0].predict(normalized(after[1], obs)[None], deterministic=True)[0][0]
            qb = [q_value(*before, obs, a) for a in (a_b, a_a)]
            qa = [q_value(*after, obs, a) for a in (a_b, a_a)]
            print(
                f"  {k:2d} {env._depth_mm:5.1f} {a_b[2]:+.2f}/{a_a[2]:+.2f} "
                f"{qb[0]:6.0f} {qb[1]:6.0f}   {qa[0]:6.0f} {qa[1]:6.0f}"
            )
            obs, reward, terminated, truncated, info = env.step(a_b)
            ret, done, k = ret + float(reward), terminated or truncated, k + 1
        print(f"  the episode's return: {ret:.1f}, success {bool(info.get('is_success'))}")


if __name__ == "__main__":
    main()
