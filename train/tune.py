"""Ray Tune sweep (ASHA) over the PPO hyperparameters of ``train/hyperparams/ppo.yml``.

Each trial is one ``train/train.py`` run in a subprocess, with its own run folder
``OUT/runs/ppo/<trial id>/`` (config.yml, eval_metrics.csv, models, TensorBoard), started with the
YAML's block for ``--env`` and the trial's values as ``-params key:value`` overrides. As the run writes
a row to its ``eval_metrics.csv`` (every ``--eval-freq`` steps) the trial reports it to Tune; ASHA
(``ray.tune.schedulers.ASHAScheduler``, time attribute ``timesteps``) stops the trials that trail at
each rung, which ends their train.py process (its folder keeps the best model of its evaluations so far; a
trial that reaches ``--timesteps`` also has ``last_model.zip``). At the end the best trial's configuration is printed
and written to ``OUT/best.yml`` (the YAML block with the best values, for ``train/train.py -conf``) and
every trial to ``OUT/trials.csv``.

The search space (``SPACE``): learning rate (log-uniform 1e-4..1e-3), n_steps (256, 512, 1024),
batch size (64, 128, 256), n_epochs (5, 10), GAE lambda (0.9, 0.95, 0.98), clip range (0.1, 0.2,
0.3), entropy coefficient (log-uniform 1e-6..1e-2). The discount ``gamma`` is left out: the env's
reward shaping takes the agent's gamma as a keyword (README), so a sweep over it changes the task.

    python train/tune.py --samples 8 --timesteps 200000 --eval-freq 20000 --out runs/tune
    python train/tune.py --samples 2 --timesteps 2048 --eval-freq 512 --out /tmp/tune   # smoke (~1-2 min)
    python train/tune.py --ray-address auto ...                                          # on a cluster

The metric (``--metric``) is the evaluation's ``mean_reward`` by default (PPO from scratch does not yet
succeed, so ``success_rate`` is 0 for every trial and cannot rank them). Needs ``pip install
'huminitive-env[tune]'``. Each trial asks Tune for ``--cpus-per-trial`` CPUs (default 1: one
DummyVecEnv process); on a cluster every node needs this checkout at the same path. Ray is started (or
joined, ``--ray-address``) by :func:`huminitive_env.jobs.init_ray`, as for the job runner: the trials run at
this process's niceness and get its import folders and ``MUJOCO_GL``.
"""

from __future__ import annotations

import argparse
import csv
import logging
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
try:
    import huminitive_env  # noqa: F401
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(ROOT))

from huminitive_env.jobs import Backend, init_ray  # noqa: E402

TRAIN = ROOT / "train" / "train.py"
DEFAULT_CONF = ROOT / "train" / "hyperparams" / "ppo.yml"
METRICS = ("mean_reward", "success_rate")


def space():
    from ray import tune

    return {
        "learning_rate": tune.loguniform(1e-4, 1e-3),
        "n_steps": tune.choice([256, 512, 1024]),
        "batch_size": tune.choice([64, 128, 256]),
        "n_epochs": tune.choice([5, 10]),
        "gae_lambda": tune.choice([0.9, 0.95, 0.98]),
        "clip_range": tune.choice([0.1, 0.2, 0.3]),
        "ent_coef": tune.loguniform(1e-6, 1e-2),
    }


def _die_with_parent():  # Linux: the train.py process ends when the trial's actor process does
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _rows(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        return [r for r in csv.DictReader(f) if r.get("timesteps")]


def trial(config: dict) -> None:
    """One Tune trial: train/train.py with the trial's overrides; every new eval_metrics.csv row is reported."""
    from ray import tune

    opts = config["_options"]
    name = tune.get_context().get_trial_id()
    run = Path(opts["out"]) / "runs" / "ppo" / name
    params = [f"{k}:{config[k]!r}" for k in sorted(config) if not k.startswith("_")]
    cmd = [sys.executable, str(TRAIN), "--algo", "ppo", "-conf", opts["conf"], "--env", opts["env"],
           "--seed", str(opts["seed"]), "-n", str(opts["timesteps"]), "--log-folder", str(Path(opts["out"]) / "runs"),
           "--run-name", name, "--eval-freq", str(opts["eval_freq"]), "--eval-episodes", str(opts["eval_episodes"]),
           "--save-freq", "0", "--vec-env", "dummy", "--no-progress-bar", "-v", "0", "-params", *params]
    env = dict(os.environ)  # train.py finds the package itself when it is not installed
    env.setdefault("MUJOCO_GL", "egl")
    run.parent.mkdir(parents=True, exist_ok=True)
    with open(run.parent / f"{name}.log", "w") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, preexec_fn=_die_with_parent)
    seen = 0
    try:
        while True:
            code = proc.poll()
            for r in _rows(run / "eval_metrics.csv")[seen:]:
                if code is None and int(r["timesteps"]) >= opts["timesteps"]:
                    break  # Tune ends a trial at max_t: first let train.py save its last model and exit
                tune.report({"timesteps": int(r["timesteps"]), "mean_reward": float(r["mean_reward"]),
                             "success_rate": float(r["success_rate"]), "damage_rate": float(r["damage_rate"]),
                             "run_folder": str(run)})
                seen += 1
            if code is not None:
                break
            time.sleep(1.0)
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.wait(timeout=30)
    if proc.returncode != 0:
        tail = (run.parent / f"{name}.log").read_text(errors="replace")[-2000:]
        raise RuntimeError(f"train/train.py exited with code {proc.returncode}:\n{tail}")
    if seen == 0:
        raise RuntimeError(f"{run}: train/train.py wrote no evaluation (is --eval-freq above --timesteps?)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 epilog="See the module docstring (python -c 'help(...)') and docs/parallel.md.")
    ap.add_argument("--env", default="Huminitive-PickPlace-v0")
    ap.add_argument("-conf", "--hyperparams-file", type=Path, default=DEFAULT_CONF)
    ap.add_argument("--samples", type=int, default=8, help="trials (default 8)")
    ap.add_argument("--timesteps", type=int, default=200_000, help="most env steps of a trial (ASHA max_t)")
    ap.add_argument("--eval-freq", type=int, default=20_000, help="train.py evaluates (and reports) every N steps")
    ap.add_argument("--eval-episodes", type=int, default=10)
    ap.add_argument("--grace", type=int, default=None, help="ASHA grace period in env steps (default 2 x --eval-freq)")
    ap.add_argument("--reduction-factor", type=int, default=2)
    ap.add_argument("--metric", choices=METRICS, default="mean_reward")
    ap.add_argument("--seed", type=int, default=0, help="seed of every trial's training and of the sampler")
    ap.add_argument("--cpus-per-trial", type=float, default=1.0)
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="CPUs of the local Ray")
    ap.add_argument("--ray-address", default=None, metavar="ADDR", help="run on this Ray cluster instead")
    ap.add_argument("--out", type=Path, default=Path("runs/tune"), help="trial run folders, Tune's state, best.yml")
    args = ap.parse_args(argv)
    for name in ("samples", "timesteps", "eval_freq", "eval_episodes", "reduction_factor"):
        if getattr(args, name) < 1:
            raise SystemExit(f"--{name.replace('_', '-')} must be >= 1")
    if args.eval_freq > args.timesteps:
        raise SystemExit("--eval-freq must be <= --timesteps (a trial reports at each evaluation)")
    if not args.hyperparams_file.is_file():
        raise SystemExit(f"hyperparameter file {args.hyperparams_file} not found")
    block = yaml.safe_load(args.hyperparams_file.read_text()) or {}
    if args.env not in block:
        raise SystemExit(f"{args.hyperparams_file} has no block for {args.env} (has: {', '.join(block)})")
    try:
        import ray
        from ray import tune
        from ray.tune.schedulers import ASHAScheduler
        from ray.tune.search import BasicVariantGenerator
    except ImportError as exc:
        raise SystemExit(f"train/tune.py needs Ray Tune ({exc}): pip install 'huminitive-env[tune]'") from None

    try:
        backend = Backend("ray", workers=args.workers, address=args.ray_address)
    except ValueError as exc:
        raise SystemExit(f"--workers / --ray-address: {exc}") from None
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    init_ray(backend, logging_level=logging.INFO)  # Tune's own progress lines are INFO
    opts = {"out": str(out), "conf": str(args.hyperparams_file.resolve()), "env": args.env, "seed": args.seed,
            "timesteps": args.timesteps, "eval_freq": args.eval_freq, "eval_episodes": args.eval_episodes}
    scheduler = ASHAScheduler(time_attr="timesteps", max_t=args.timesteps, grace_period=args.grace or min(
        args.timesteps, 2 * args.eval_freq), reduction_factor=args.reduction_factor)
    tuner = tune.Tuner(
        tune.with_resources(trial, {"cpu": args.cpus_per_trial}),
        param_space={**space(), "_options": opts},
        tune_config=tune.TuneConfig(metric=args.metric, mode="max", scheduler=scheduler, num_samples=args.samples,
                                    search_alg=BasicVariantGenerator(random_state=args.seed)),
        run_config=tune.RunConfig(name="tune", storage_path=str(out / "tune_state"), verbose=1),
    )
    try:
        results = tuner.fit()
    finally:
        ray.shutdown()
    ok = [r for r in results if r.error is None and r.metrics and args.metric in r.metrics]
    if not ok:
        errs = "; ".join(str(r.error).splitlines()[0] for r in results if r.error is not None)[:2000]
        raise SystemExit(f"no trial finished an evaluation ({errs})")
    best = max(ok, key=lambda r: r.metrics[args.metric])
    values = {k: v for k, v in best.config.items() if not k.startswith("_")}
    from huminitive_env.atomic import write_text_atomic

    tuned = {args.env: {**block[args.env], **values}}
    header = (f"# train/tune.py: best of {len(list(results))} trials by {args.metric} "
              f"({best.metrics[args.metric]:.4g} at {best.metrics['timesteps']} steps; run {best.metrics['run_folder']})\n")
    write_text_atomic(out / "best.yml", header + yaml.safe_dump(tuned, sort_keys=False))
    searched = list(space())
    fields = ["trial", "status", "timesteps", "mean_reward", "success_rate", "damage_rate", *searched, "run_folder"]
    lines = [",".join(fields)]
    for r in results:
        m = r.metrics or {}
        row = {"trial": m.get("trial_id", ""), "status": "error" if r.error else "ok", **{k: m.get(k, "") for k in (
            "timesteps", "mean_reward", "success_rate", "damage_rate", "run_folder")},
            **{k: r.config.get(k, "") for k in searched}}
        lines.append(",".join("" if isinstance(row[f], float) and not math.isfinite(row[f]) else str(row[f])
                              for f in fields))
    write_text_atomic(out / "trials.csv", "\n".join(lines) + "\n")
    print(f"best trial ({args.metric} {best.metrics[args.metric]:.4g} at {best.metrics['timesteps']} steps): "
          + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items()))
    print(f"wrote {out / 'best.yml'} (train with: python train/train.py --algo ppo -conf {out / 'best.yml'}) "
          f"and {out / 'trials.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
