"""Benchmark: off-policy (SAC / TQC + HER) training throughput against PPO's, in one run.

Every configuration trains on this machine for a fixed number of environment steps after its
warm-up (``learning_starts`` for the off-policy ones, one rollout for PPO) and reports env steps
per second of wall time, learner included, and its ratio to PPO's rate measured in the same run:

* ``ppo``: PPO on Huminitive-PickPlace-v0 with train/hyperparams/ppo_residual.yml's optimiser settings
  (2 SubprocVecEnv workers, n_steps 1024, batch 256, 5 epochs, 2x128 networks), no wrappers;
* ``sac_zoo`` / ``tqc_zoo``: SAC and TQC + HER on Huminitive-PickPlaceGoal-v0 with
  rl-baselines3-zoo's defaults for goal-conditioned manipulation (one env, train_freq 1,
  gradient_steps 1, batch 2048, 3x512 networks: the zoo's FetchPickAndPlace settings);
* ``tqc_fast``: the settings of train/hyperparams/tqc.yml (the file's Huminitive-PickPlaceGoal-v0
  entry: several envs stepped together, gradient steps batched per train_freq, smaller batch
  and networks).

    python bench/bench_offpolicy.py [--steps 2000] [--only tqc_fast,ppo] [--threads 2]

What it does not measure: whether a setting learns as well per env step (that is a training
question: docs/training.md's curves). The rates include the first updates' cost only after the
warm-up, so they are the steady-state rates a long run sees.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "train"))

GOAL_ENV = "Huminitive-PickPlaceGoal-v0"
FLAT_ENV = "Huminitive-PickPlace-v0"
ZOO_OFFPOLICY = dict(n_envs=1, batch_size=2048, buffer_size=200_000, gamma=0.95, learning_rate=1e-3, tau=0.05,
                     train_freq=1, gradient_steps=1, learning_starts=1000,
                     policy_kwargs=dict(net_arch=[512, 512, 512]))
"""rl-baselines3-zoo's hyperparameters for FetchPickAndPlace (sac.yml / tqc.yml), buffer shortened for a benchmark."""


def _her_kwargs():
    from stable_baselines3 import HerReplayBuffer

    return dict(replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs=dict(goal_selection_strategy="future", n_sampled_goal=4, copy_info_dict=True))


def _venv(env_id: str, n: int, subproc: bool, seed: int):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    import huminitive_env  # noqa: F401

    cls = SubprocVecEnv if (subproc and n > 1) else DummyVecEnv
    kw = {"start_method": "fork"} if cls is SubprocVecEnv else {}
    return make_vec_env(env_id, n_envs=n, seed=seed, vec_env_cls=cls, vec_env_kwargs=kw)


def tqc_fast_settings() -> dict:
    """train/hyperparams/tqc.yml's Huminitive-PickPlaceGoal-v0 entry, through train/train.py's parser."""
    import train as T

    hp = T.read_hyperparams(ROOT / "train" / "hyperparams" / "tqc.yml", GOAL_ENV)
    hp["n_timesteps"] = 1
    parts = T.split_hyperparams(hp, "tqc")
    kw = dict(parts["model_kwargs"])
    kw.pop("policy")
    return dict(kw, n_envs=parts["n_envs"])


def configs() -> dict:
    return {
        "ppo": ("ppo", FLAT_ENV, dict(n_envs=2, subproc=True, n_steps=1024, batch_size=256, n_epochs=5,
                                      policy_kwargs=dict(net_arch=dict(pi=[128, 128], vf=[128, 128])))),
        "sac_zoo": ("sac", GOAL_ENV, dict(ZOO_OFFPOLICY, **_her_kwargs())),
        "tqc_zoo": ("tqc", GOAL_ENV, dict(ZOO_OFFPOLICY, **_her_kwargs())),
        "tqc_fast": ("tqc", GOAL_ENV, tqc_fast_settings()),
    }


def measure(name: str, algo: str, env_id: str, kw: dict, steps: int, seed: int = 0) -> dict:
    import stable_baselines3 as sb3

    kw = dict(kw)
    n_envs = int(kw.pop("n_envs", 1))
    subproc = bool(kw.pop("subproc", False))
    if algo == "tqc":
        from sb3_contrib import TQC as cls
    else:
        cls = {"ppo": sb3.PPO, "sac": sb3.SAC}[algo]
    policy = "MultiInputPolicy" if env_id == GOAL_ENV else "MlpPolicy"
    venv = _venv(env_id, n_envs, subproc, seed)
    try:
        model = cls(policy, venv, seed=seed, verbose=0, device="cpu", **kw)
        warm = int(kw.get("learning_starts", 0)) if algo != "ppo" else int(kw["n_steps"]) * n_envs
        model.learn(total_timesteps=warm + n_envs, progress_bar=False)   # warm-up (+ the first update)
        done0 = model.num_timesteps
        t0 = time.perf_counter()
        model.learn(total_timesteps=steps, reset_num_timesteps=False, progress_bar=False)
        wall = time.perf_counter() - t0
        done = model.num_timesteps - done0
    finally:
        venv.close()
    return {"config": name, "algo": algo, "env": env_id, "n_envs": n_envs, "steps": int(done), "wall_s": wall,
            "steps_per_s": done / wall,
            "settings": {k: kw[k] for k in ("train_freq", "gradient_steps", "batch_size", "n_steps") if k in kw},
            "net_arch": (kw.get("policy_kwargs") or {}).get("net_arch")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=2000, help="env steps measured per configuration (after warm-up)")
    ap.add_argument("--only", default=None, help="comma list of configurations (default: all)")
    ap.add_argument("--threads", type=int, default=2, help="torch threads of the learner (default 2)")
    args = ap.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(args.threads)
    table = configs()
    names = args.only.split(",") if args.only else list(table)
    unknown = [n for n in names if n not in table]
    if unknown:
        ap.error(f"unknown configuration(s) {unknown}; known: {', '.join(table)}")
    if "ppo" not in names:
        names = ["ppo"] + names   # the ratios are to PPO's rate of this run
    rows = []
    for n in names:
        algo, env_id, kw = table[n]
        # the zoo defaults are slow: a tenth of the steps gives their rate to a few per cent
        steps = max(200, args.steps // 10) if n.endswith("_zoo") else args.steps
        rows.append(measure(n, algo, env_id, kw, steps))
        print(f"  {n}: {rows[-1]['steps_per_s']:.1f} env steps/s ({rows[-1]['steps']} steps, "
              f"{rows[-1]['wall_s']:.1f} s)", flush=True)
    ppo = next(r for r in rows if r["config"] == "ppo")["steps_per_s"]
    print(f"\n# off-policy throughput, {args.threads} torch thread(s), {os.cpu_count()} cores "
          f"(ratios to PPO in this run)\n")
    print("| config | algo | env | n_envs | train_freq | gradient_steps | batch | net | env steps/s | x PPO |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        s = r["settings"]
        print(f"| {r['config']} | {r['algo']} | {r['env']} | {r['n_envs']} | {s.get('train_freq', '-')} | "
              f"{s.get('gradient_steps', '-')} | {s.get('batch_size', '-')} | {r['net_arch']} | "
              f"{r['steps_per_s']:.1f} | {r['steps_per_s'] / ppo:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
