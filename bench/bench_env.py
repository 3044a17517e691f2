"""Benchmark: Huminitive-PickPlace-v0 env steps/s against the raw physics, in one run.

Prints (best of --repeats, all measured in this run):
  * env.step rate of Huminitive-PickPlace-v0 (random actions, default joint_delta mode);
  * raw physics: bare ``mujoco.mj_step`` on the same compiled model, frame_skip steps per env
    step (the physics limit), and the ratio env time / raw time (overhead of PID, joint
    friction, gripper laws, damage monitor, observation, reward);
  * the share of the env's wall time spent inside mj_step on the very same trajectory (the
    kernel times each mj_step call), i.e. env time / physics time without any replay bias;
  * the same env with the compiled kernel switched off (Python substeps), for reference;
  * the env with an identified model of per-step effects (lag T = 20 ms + sensor offset 0.01 rad
    on every joint; ``identified_model=``), compiled kernel vs Python substeps;
  * Gymnasium's Pusher-v5 (a 7-joint arm pushing an object, similar size) and its own
    raw-physics ratio.

    python bench/bench_env.py [--steps 2000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import gymnasium as gym
import mujoco
import numpy as np

import huminitive_env  # noqa: F401  (registers the env)


def _best(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _env_rate(env, steps: int, repeats: int, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps,) + env.action_space.shape).astype(np.float32)

    def run():
        env.reset(seed=seed)
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()

    return steps / _best(run, repeats)


def _raw_rate(model, data, frame_skip: int, steps: int, repeats: int) -> float:
    def run():
        for _ in range(steps):
            mujoco.mj_step(model, data, nstep=frame_skip)

    return steps / _best(run, repeats)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rows = []

    env = gym.make("Huminitive-PickPlace-v0").unwrapped
    compiled = env.sim.compiled
    r_env = _env_rate(env, args.steps, args.repeats)
    env.reset(seed=0)
    r_raw = _raw_rate(env.model, env.data, env.frame_skip, args.steps, args.repeats)
    rows.append(("Huminitive-PickPlace-v0" + (" (compiled kernel)" if compiled else " (Python substeps)"),
                 r_env, r_raw, env.frame_skip))
    same_traj = None
    if compiled:
        env.sim._kernel.start_timing()
        rng = np.random.default_rng(1)
        env.reset(seed=1)
        t0 = time.perf_counter()
        for _ in range(args.steps):
            _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 5).astype(np.float32))
            if term or trunc:
                env.reset()
        wall = time.perf_counter() - t0
        same_traj = (wall, env.sim._kernel.mjstep_seconds)

    env_py = gym.make("Huminitive-PickPlace-v0").unwrapped
    env_py.sim._kernel = None  # force the Python reference path
    r_py = _env_rate(env_py, max(args.steps // 4, 100), args.repeats)
    rows.append(("Huminitive-PickPlace-v0 (Python substeps)", r_py, r_raw, env_py.frame_skip))

    with tempfile.TemporaryDirectory() as tmp:
        from huminitive_env.identify.model import Model

        path = os.path.join(tmp, "lag_offset.json")
        Model().add("lag", time_constant_s=0.02).add("sensor_offset", offset_rad=0.01).save(path)
        env_id = gym.make("Huminitive-PickPlace-v0", identified_model=path).unwrapped
        env_id.reset(seed=0)  # its own raw rate: the model's joints are frictionless (no friction effect)
        r_raw_id = _raw_rate(env_id.model, env_id.data, env_id.frame_skip, args.steps, args.repeats)
        if env_id.sim.compiled:
            rows.append(("Huminitive-PickPlace-v0, identified lag+offset (compiled kernel)",
                         _env_rate(env_id, args.steps, args.repeats), r_raw_id, env_id.frame_skip))
        env_id.sim._kernel = None
        rows.append(("Huminitive-PickPlace-v0, identified lag+offset (Python substeps)",
                     _env_rate(env_id, max(args.steps // 4, 100), args.repeats), r_raw_id, env_id.frame_skip))

    pusher = gym.make("Pusher-v5").unwrapped
    r_p = _env_rate(pusher, args.steps, args.repeats)
    pusher.reset(seed=0)
    r_p_raw = _raw_rate(pusher.model, pusher.data, pusher.frame_skip, args.steps, args.repeats)
    rows.append(("Gymnasium Pusher-v5", r_p, r_p_raw, pusher.frame_skip))

    print(f"mujoco {mujoco.__version__}, gymnasium {gym.__version__}; {args.steps} env steps, best of {args.repeats}")
    print("| env | frame_skip | env steps/s | raw mj_step (same model, same substeps) steps/s | env time / raw time |")
    print("|---|---|---|---|---|")
    for name, r, raw, fs in rows:
        print(f"| {name} | {fs} | {r:,.0f} | {raw:,.0f} | {raw / r:.2f} |")
    if same_traj is not None:
        wall, phys = same_traj
        print(f"\nSame trajectory, timed inside the kernel: env wall {wall:.3f} s, of which mj_step {phys:.3f} s; "
              f"env time / physics time = {wall / phys:.2f} (overhead {100 * (wall / phys - 1):.0f} %)")


if __name__ == "__main__":
    main()
