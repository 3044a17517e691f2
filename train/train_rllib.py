"""Train ``Huminitive-PickPlace-v0``, unmodified, with RLlib's PPO and several env runners.

The environment is given to RLlib by its Gymnasium id (``config.environment("Huminitive-PickPlace-v0")``):
RLlib makes it with ``gym.make`` in every env runner, no wrapper or registration of RLlib's own. Env
runner processes import ``huminitive_env`` (which registers the ids) before they make it, through Ray's
``worker_process_setup_hook``, set by :func:`huminitive_env.jobs.init_ray`, which starts (or joins,
``--ray-address``) Ray here as for the job runner: env runners at this process's niceness, with its
import folders as ``PYTHONPATH`` and ``MUJOCO_GL``. The run's RLlib checkpoint and a ``metrics.csv``
(one row per training iteration: env steps, mean episode return and length) go to ``--out``.

    python train/train_rllib.py --timesteps 4000 --env-runners 2 --out /tmp/rllib     # smoke run
    python train/train_rllib.py --timesteps 1000000 --env-runners 2 --ray-address auto --out runs/rllib

Needs RLlib (``pip install 'huminitive-env[rllib]'``). RLlib 2.61 pins gymnasium 1.2.2, older than the
1.4.0 this package is tested with: install it in a virtual environment of its own (docs/parallel.md).
The hyperparameters follow ``train/hyperparams/ppo.yml`` where RLlib has the same knob (lr, gamma,
GAE lambda, clip, epochs, minibatch, 2x256 networks); the exploration aids of that file
(``BaselineStartReset``, per-action initial std) are Stable-Baselines3 wrappers and callbacks and are
left out here: this is the environment under RLlib as it is.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import io
import logging
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "Huminitive-PickPlace-v0"


def import_envs() -> None:
    """Ray's worker_process_setup_hook: register the Gymnasium ids in every Ray worker (env runners)."""
    import huminitive_env  # noqa: F401


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", default=ENV_ID)
    ap.add_argument("--object", default="random", help="the env's object keyword (default random)")
    ap.add_argument("--timesteps", type=int, default=4000, help="env steps to train for (default 4000)")
    ap.add_argument("--env-runners", type=int, default=2, help="RLlib env runner processes (default 2)")
    ap.add_argument("--batch", type=int, default=1000, help="train batch size [env steps] (default 1000)")
    ap.add_argument("--minibatch", type=int, default=250)
    ap.add_argument("--epochs", type=int, default=5)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=None, help="CPUs of the local Ray (default: env runners + 1)")
    ap.add_argument("--ray-address", default=None, metavar="ADDR", help="run on this Ray cluster instead")
    ap.add_argument("--out", type=Path, default=Path("runs/rllib"))
    args = ap.parse_args(argv)
    for name in ("timesteps", "batch", "minibatch", "epochs"):
        if getattr(args, name) < 1:
            raise SystemExit(f"--{name} must be >= 1")
    if args.env_runners < 0:
        raise SystemExit("--env-runners must be >= 0")
    if args.minibatch > args.batch:
        raise SystemExit("--minibatch must be <= --batch")
    try:
        import ray
        from ray.rllib.algorithms.ppo import PPOConfig
    except ImportError as exc:
        raise SystemExit(f"train/train_rllib.py needs RLlib ({exc}): pip install 'huminitive-env[rllib]' "
                         "(in a virtual environment of its own: RLlib pins an older gymnasium)") from None
    folders = [str(ROOT / "train")]  # this file, for the workers' setup hook
    if importlib.util.find_spec("huminitive_env") is None:  # not installed: the checkout (without its C kernel)
        folders.insert(0, str(ROOT))
    sys.path[:0] = folders
    os.environ.setdefault("MUJOCO_GL", "egl")
    import_envs()
    from huminitive_env.jobs import Backend, init_ray

    try:
        backend = Backend("ray", workers=args.workers or args.env_runners + 1, address=args.ray_address)
    except ValueError as exc:
        raise SystemExit(f"--workers / --ray-address: {exc}") from None
    # the workers get sys.path's checkout folders (train/ for the hook) as PYTHONPATH, and MUJOCO_GL
    init_ray(backend, setup_hook="train_rllib.import_envs", logging_level=logging.INFO)
    config = (
        PPOConfig()
        .environment(args.env, env_config={"object": args.object})
        .env_runners(num_env_runners=args.env_runners, num_envs_per_env_runner=1)
        .training(lr=args.lr, gamma=0.99, lambda_=0.95, clip_param=0.2, num_epochs=args.epochs,
                  train_batch_size_per_learner=args.batch, minibatch_size=args.minibatch, vf_clip_param=math.inf)
        .rl_module(model_config={"fcnet_hiddens": [256, 256]})
        .debugging(seed=args.seed)
    )
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    t0 = time.perf_counter()
    try:
        algo = config.build_algo()
        steps = 0
        while steps < args.timesteps:
            r = algo.train()
            steps = int(r["num_env_steps_sampled_lifetime"])
            env = r.get("env_runners", {})
            rows.append({"iteration": len(rows) + 1, "env_steps": steps,
                         "episode_return_mean": env.get("episode_return_mean", float("nan")),
                         "episode_len_mean": env.get("episode_len_mean", float("nan")),
                         "wall_s": time.perf_counter() - t0})
            print(f"iteration {len(rows)}: {steps} env steps, episode return mean "
                  f"{rows[-1]['episode_return_mean']:.2f}, {rows[-1]['wall_s']:.0f} s", flush=True)
        ckpt = algo.save_to_path(str(out / "checkpoint"))
        algo.stop()
    finally:
        ray.shutdown()
    from huminitive_env.atomic import write_text_atomic

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    write_text_atomic(out / "metrics.csv", buf.getvalue())
    print(f"{steps} env steps with {args.env_runners} env runners in {time.perf_counter() - t0:.0f} s; checkpoint "
          f"{ckpt}; metrics {out / 'metrics.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
