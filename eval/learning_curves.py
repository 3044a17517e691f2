"""Learning curves of training runs: success rate and broken eggs against env steps, per seed.

Every checkpoint of every run (``<run>/checkpoints/rl_model_<steps>_steps.zip``, written by
``train/train.py``) is evaluated on the plain env, acting alone (training-only wrappers such as the
exploration aid are left out), for ``--episodes`` seeded episodes per object. Episode ``i`` uses
seed ``--seed + i`` for every checkpoint, so the points of one curve differ only by the policy.
The x axis is env steps: the agent's steps plus the steps the exploration aid's baseline took in
resets (``baseline_start_steps``, read from the run's ``eval_metrics.csv`` and interpolated).

    python eval/learning_curves.py runs/scratch/ppo/ppo_seed* --episodes 20 --out docs/img/learning_curves_ppo_scratch.png
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import multiprocessing
import os
import re
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from huminitive_env.atomic import save_figure_atomic, write_text_atomic  # noqa: E402

OBJECTS = ("egg", "tomato")
CHECKPOINT = re.compile(r"rl_model_(\d+)_steps\.zip")


def checkpoints(run: Path) -> list[tuple[int, Path]]:
    """(agent steps, zip) of a run folder's checkpoints, in step order."""
    found = [(int(m.group(1)), p) for p in (run / "checkpoints").glob("rl_model_*_steps.zip")
             if (m := CHECKPOINT.fullmatch(p.name))]
    return sorted(found)


def baseline_steps_at(run: Path, steps: np.ndarray) -> np.ndarray:
    """The exploration aid's baseline env steps at agent step counts ``steps`` (0 without the aid)."""
    path = run / "eval_metrics.csv"
    if not path.is_file():
        return np.zeros(len(steps))
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("baseline_start_steps") not in (None, "")]
    if not rows:
        return np.zeros(len(steps))
    t = np.array([0.0] + [float(r["timesteps"]) for r in rows])
    b = np.array([0.0] + [float(r["baseline_start_steps"]) for r in rows])
    slope = b[-1] / t[-1] if t[-1] > 0 else 0.0  # past the last evaluation: the run's average rate
    return np.where(steps <= t[-1], np.interp(steps, t, b), b[-1] + slope * (steps - t[-1]))


def _job(job: dict) -> dict:
    import gymnasium as gym
    import torch

    import huminitive_env  # noqa: F401
    from huminitive_env.evaluation import run_episode
    from huminitive_env.rl import BaselineStartReset
    from huminitive_env.rl.policy import load_policy

    torch.set_num_threads(1)
    pol = load_policy(job["model"], name=job["run"])
    env = gym.make(job["env_id"], object=job["object"], **pol.env_kwargs)
    if job.get("start_phase"):  # diagnosis: the policy from a state inside a baseline phase
        env = BaselineStartReset(env, probability=1.0, phases=(job["start_phase"],))
    res = [asdict(run_episode(env, pol, job["seed"] + i)) for i in range(job["episodes"])]
    env.close()
    return {**job, "success": sum(r["success"] for r in res), "broken": sum(r["broken"] for r in res),
            "bruised": sum(r["bruised"] for r in res)}


def plot(rows: list[dict], path: Path, title: str) -> None:
    from huminitive_env.plots import _plt

    fig, axes = _plt().subplots(1, 2, figsize=(10, 3.6))
    runs = sorted({r["run"] for r in rows})
    for obj, ls in zip(OBJECTS, ("-", "--")):
        for i, run in enumerate(runs):
            pts = sorted((r["env_steps"], r["success"] / r["episodes"]) for r in rows
                         if r["run"] == run and r["object"] == obj)
            if pts:
                x, y = zip(*pts)
                axes[0].plot(np.array(x) / 1e6, 100 * np.array(y), ls, color=f"C{i}", label=f"{run} {obj}")
    for i, run in enumerate(runs):
        pts = sorted((r["env_steps"], r["broken"] / r["episodes"]) for r in rows if r["run"] == run and r["object"] == "egg")
        if pts:
            x, y = zip(*pts)
            axes[1].plot(np.array(x) / 1e6, 100 * np.array(y), color=f"C{i}", label=run)
    axes[0].set(xlabel="env steps [1e6] (agent + exploration aid)", ylabel="success [%]", ylim=(-3, 103), title="success")
    axes[1].set(xlabel="env steps [1e6] (agent + exploration aid)", ylabel="broken eggs [%]", ylim=(-3, 103),
                title="broken eggs")
    axes[0].axhline(90, color="0.6", lw=0.8, ls=":")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=120)


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=Path, help="train/train.py run folders (one per seed)")
    p.add_argument("--episodes", type=int, default=20, help="episodes per object and checkpoint (default 20)")
    p.add_argument("--seed", type=int, default=5000, help="seed of the first episode (default 5000)")
    p.add_argument("--out", type=Path, default=None,
                   help="PNG of the curves and a .csv beside it (with --by-start-phase: the .csv only)")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    p.add_argument("--json", action="store_true", help="print the rows as JSON on stdout")
    p.add_argument("--by-start-phase", type=int, default=0, metavar="N",
                   help="instead: each run's last model started inside each baseline phase (BaselineStartReset, "
                        "N episodes per object and phase) and from the plain reset: which stages it has learned")
    args = p.parse_args(argv)
    if args.episodes < 1:
        raise SystemExit("--episodes must be >= 1")
    jobs = []
    for run in args.runs:
        if not run.is_dir():
            raise SystemExit(f"no run folder {run}")
        cps = checkpoints(run)
        if not cps:
            raise SystemExit(f"{run} has no checkpoints/rl_model_<steps>_steps.zip")
        env_id, final = "Huminitive-PickPlace-v0", None
        if (run / "config.yml").is_file():
            from huminitive_env.rl.policy import load_config

            cfg = load_config(run / "config.yml")
            env_id, final = cfg.get("env_id") or env_id, cfg.get("final_timesteps")
        if env_id != "Huminitive-PickPlace-v0":
            raise SystemExit(f"{run} trained on {env_id}: this script evaluates Huminitive-PickPlace-v0 policies")
        if args.by_start_phase > 0:
            from huminitive_env.rl.demo_starts import STARTABLE_PHASES

            for phase in ("",) + STARTABLE_PHASES[1:]:
                for obj in OBJECTS:
                    jobs.append({"run": run.name, "env_id": env_id, "model": str(run / "last_model.zip"),
                                 "timesteps": int(final or cps[-1][0]), "env_steps": 0, "object": obj, "start_phase": phase,
                                 "episodes": args.by_start_phase, "seed": args.seed})
            continue
        steps = np.array([s for s, _ in cps], dtype=float)
        aid = baseline_steps_at(run, steps)
        for (s, model), b in zip(cps, aid):
            for obj in OBJECTS:
                jobs.append({"run": run.name, "env_id": env_id, "model": str(model), "timesteps": s,
                             "env_steps": int(round(s + b)), "object": obj, "episodes": args.episodes,
                             "seed": args.seed})
    t0 = time.time()
    if args.workers > 1:
        with multiprocessing.get_context("fork").Pool(args.workers) as pool:
            rows = pool.map(_job, jobs, chunksize=1)
    else:
        rows = [_job(j) for j in jobs]
    if not args.json:
        for r in rows:
            print(f"{r['run']:>14} {r['timesteps']:>9} {r['env_steps']:>9} {r.get('start_phase') or '-':>9} "
                  f"{r['object']:>6}: success "
                  f"{r['success']}/{r['episodes']}, broken {r['broken']}, bruised {r['bruised']}", flush=True)
        print(f"{len(jobs)} evaluations in {time.time() - t0:.0f} s")
    if args.out is not None:
        cols = ["run", "timesteps", "env_steps", "start_phase", "object", "episodes", "success", "broken", "bruised",
                "seed", "model"]
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
        write_text_atomic(args.out.with_suffix(".csv"), buf.getvalue())
        if not args.by_start_phase:
            plot(rows, args.out, f"{len(args.runs)} runs; {args.episodes} episodes per object and checkpoint, "
                                 f"seeds {args.seed}..{args.seed + args.episodes - 1}")
    if args.json:
        print(json.dumps(rows))
    return {"rows": rows}


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    main()
