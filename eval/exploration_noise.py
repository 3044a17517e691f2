"""What exploration noise does from states of the baseline's cycle: a zero-mean Gaussian policy.

A fresh PPO policy acts like this one: its mean is near 0 and its noise has a std per action
(joint-target changes, grip). Episodes start inside one baseline phase
(:class:`huminitive_env.rl.BaselineStartReset`, probability 1) and run to their end or
``--steps``; the table counts successes and damaged objects (egg cracked or tomato bruised).
It is the measurement behind train/hyperparams/ppo.yml's per-action std (docs/training.md).

    python eval/exploration_noise.py --episodes 12
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

DEFAULT_STDS = ("0.22,0.22", "0.6,0.6", "0.05,0.5", "0.1,0.5", "0,0.5", "0.1,0", "0.15,0.4")
"""(joint std, grip std) pairs: one std for all actions, then per-action ones."""


def run(joint_std: float, grip_std: float, phase: str, episodes: int, steps: int, seed: int) -> tuple[int, int]:
    """(successes, damaged) of ``episodes`` episodes from ``phase`` starts under zero-mean noise."""
    import gymnasium as gym

    import huminitive_env  # noqa: F401
    from huminitive_env.rl import BaselineStartReset

    env = BaselineStartReset(gym.make("Huminitive-PickPlace-v0", object="random"), probability=1.0, phases=(phase,))
    rng = np.random.default_rng(seed)
    std = np.array([joint_std] * 4 + [grip_std])
    succ = dmg = 0
    for ep in range(episodes):
        env.reset(seed=seed + ep)
        for _ in range(steps):
            _, _, terminated, truncated, info = env.step(np.clip(std * rng.standard_normal(5), -1, 1).astype(np.float32))
            if terminated or truncated:
                break
        succ += bool(info["is_success"])
        dmg += bool(info["object_broken"] or info["object_bruised"])
    return succ, dmg


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--stds", nargs="+", default=list(DEFAULT_STDS), metavar="JOINT,GRIP",
                   help="std pairs (joint-target changes, grip), in action units (default: %(default)s)")
    p.add_argument("--phases", nargs="+", default=["release", "lower", "transport"])
    p.add_argument("--episodes", type=int, default=12, help="episodes per std pair and phase (default 12)")
    p.add_argument("--steps", type=int, default=300, help="longest episode after the start [env steps] (default 300)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    rows = []
    print("| joint std | grip std | start phase | successes | damaged |\n|---|---|---|---|---|")
    for pair in args.stds:
        try:
            js, gs = (float(x) for x in pair.split(","))
        except ValueError:
            raise SystemExit(f"--stds takes JOINT,GRIP pairs of numbers, got {pair!r}") from None
        if js < 0 or gs < 0:
            raise SystemExit(f"stds must be >= 0, got {pair!r}")
        for phase in args.phases:
            s, d = run(js, gs, phase, args.episodes, args.steps, args.seed)
            rows.append({"joint_std": js, "grip_std": gs, "phase": phase, "successes": s, "damaged": d,
                         "episodes": args.episodes})
            print(f"| {js:g} | {gs:g} | {phase} | {s}/{args.episodes} | {d}/{args.episodes} |", flush=True)
    return rows


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    main()
