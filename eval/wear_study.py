"""Wear study: how the PID baseline and a learned policy degrade as the joints' friction drifts.

The joints' Coulomb friction follows :class:`huminitive_env.params.FrictionWear` over the
simulated operating time (factor ``1 + (run_in - 1) exp(-t / tau) + wear_per_hour * t / 3600``;
Stribeck and viscous parts unchanged). Hours of operation are not simulated step by step:
for each checkpoint ``t`` of ``--hours`` an environment is built with ``operating_time_s = t``
and runs ``--episodes`` seeded episodes per object (episode i: seed ``--seed`` + i), its
operating time then accumulating over those episodes as in normal use (seconds, against hours
between checkpoints). The same seeds are used at every checkpoint, so rows differ only by the
friction.

Reported per (policy, checkpoint), over both objects: success rate (Wilson 95 % interval),
mean cycle time and placement error of the successful episodes, and the wear factor in effect.
Written to ``--out`` (default ``eval/results/wear_study.md``) as a markdown table, with the
command line.

    python eval/wear_study.py --episodes 10 --hours 0 1 2 4 --wear-per-hour 0.5
    python eval/wear_study.py --friction-model load --run-in 1.5 --hours 0 0.02 0.1 1
    python eval/wear_study.py --ray --workers 2 --jobs-dir runs/wear_jobs   # Ray tasks; a rerun skips finished ones

Every (policy, checkpoint) is one job (``huminitive_env.jobs``): serial by default, ``--workers N``
local processes, ``--ray`` / ``--ray-address ADDR`` Ray tasks, the same numbers on each. With
``--jobs-dir`` a rerun skips the finished jobs; a learned policy's jobs carry the sha256 of its files
(model zip, VecNormalize statistics, config.yml), so a policy retrained at the same path runs again.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
try:
    import huminitive_env  # noqa: F401
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(ROOT))
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))

from huminitive_env.atomic import write_text_atomic  # noqa: E402
from huminitive_env.evaluation import ENV_ID, run_episode, summarize  # noqa: E402
from huminitive_env.jobs import add_backend_arguments, backend_from_args, file_digest, job_key, run_jobs  # noqa: E402
from huminitive_env.params import FrictionWear  # noqa: E402
from huminitive_env.rl.policy import policy_files  # noqa: E402

OBJECTS = ("egg", "tomato")
DEFAULT_POLICY = ROOT / "policies" / "ppo_residual" / "model.zip"


def make_policy(policy_path: str | None):
    """(policy, env keywords it needs); None is the PID baseline."""
    if policy_path is None:
        from huminitive_env.baseline import PIDBaselinePolicy

        return PIDBaselinePolicy(), {}
    import torch

    torch.set_num_threads(1)
    from huminitive_env.rl.policy import load_policy

    pol = load_policy(Path(policy_path), name=Path(policy_path).parent.name)
    return pol, pol.env_kwargs


def checkpoint_job(job: dict) -> dict:
    """One (policy, checkpoint): :func:`run_checkpoint` in a worker."""
    policy, env_kwargs = make_policy(job["policy"])
    return run_checkpoint(policy, env_kwargs, job["hours"], FrictionWear(**job["wear"]), job["friction_model"],
                          job["episodes"], job["seed"])


def run_checkpoint(policy, env_kwargs: dict, hours: float, wear: FrictionWear, friction_model: str,
                   episodes: int, seed: int) -> dict:
    import gymnasium as gym

    rows = []
    factor0 = wear.factor(hours * 3600.0)
    for obj in OBJECTS:
        env = gym.make(ENV_ID, object=obj, friction_wear=wear, operating_time_s=hours * 3600.0,
                       joint_friction_model=friction_model, **env_kwargs)
        for i in range(episodes):
            rows.append(run_episode(env, policy, seed + i))
        factor1 = env.unwrapped.sim.arm.wear_factor
        env.close()
    s = summarize(rows)  # success (Wilson CI), means of cycle time and placement over successes
    return {
        "hours": hours, "factor": factor0, "factor_end": factor1, "n": s["episodes"],
        "successes": sum(r.success for r in rows), "success_rate": s["success_rate"],
        "success_ci95": tuple(s["success_rate_ci95"]), "cycle_time_s": s["cycle_time_s"],
        "placement_error_m": s["placement_error_m"], "damaged": sum(r.broken or r.bruised for r in rows),
    }


def markdown(results: dict, args, wear: FrictionWear, command: str, wall_s: float) -> str:
    lines = [
        "# Wear study: policies under drifting joint friction",
        "",
        f"Command: `{command}` ({wall_s:.0f} s wall).",
        "",
        f"Joint friction model `{args.friction_model}`; wear law {wear} (Coulomb part x factor; Stribeck and "
        f"viscous parts unchanged). {args.episodes} episodes per object (egg, tomato) per checkpoint, seeds "
        f"{args.seed}..{args.seed + args.episodes - 1}, same seeds at every checkpoint. Cycle time and placement "
        "error: mean over successful episodes.",
        "",
        "| policy | operating time [h] | friction factor | success | 95 % CI | cycle time [s] | placement error [mm] "
        "| damaged |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, rows in results.items():
        for r in rows:
            lo, hi = r["success_ci95"]
            ct = f"{r['cycle_time_s']:.2f}" if math.isfinite(r["cycle_time_s"]) else "-"
            pe = f"{1e3 * r['placement_error_m']:.1f}" if math.isfinite(r["placement_error_m"]) else "-"
            lines.append(f"| {label} | {r['hours']:g} | {r['factor']:.3f} | {r['successes']}/{r['n']} "
                         f"({r['success_rate']:.0%}) | {lo:.0%}-{hi:.0%} | {ct} | {pe} | {r['damaged']} |")
    return "\n".join(lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=10, help="episodes per object per checkpoint (default 10)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--hours", type=float, nargs="+", default=[0.0, 1.0, 2.0, 4.0],
                   help="operating-time checkpoints [h] (default 0 1 2 4)")
    p.add_argument("--wear-per-hour", type=float, default=0.5,
                   help="FrictionWear.wear_per_hour [1/h] (default 0.5: x3 after 4 h)")
    p.add_argument("--run-in", type=float, default=1.0, help="FrictionWear.run_in_factor (default 1: none)")
    p.add_argument("--friction-model", choices=("constant", "load"), default="constant",
                   help="the env's joint_friction_model (default: constant, the env default the policy was trained on)")
    p.add_argument("--policy", default=str(DEFAULT_POLICY),
                   help="SB3 model zip of the learned policy ('none': baseline only)")
    p.add_argument("--out", default=str(ROOT / "eval" / "results" / "wear_study.md"))
    add_backend_arguments(p)
    return p


def main(argv: list[str] | None = None) -> dict:
    args = build_parser().parse_args(argv)
    if args.episodes < 1:
        raise SystemExit("--episodes must be >= 1")
    if any(not (math.isfinite(h) and h >= 0) for h in args.hours):
        raise SystemExit("--hours must be finite and >= 0")
    try:
        wear = FrictionWear(run_in_factor=args.run_in, wear_per_hour=args.wear_per_hour)
        for h in args.hours:
            wear.factor(h * 3600.0)
    except ValueError as exc:
        raise SystemExit(f"bad wear law: {exc}") from None
    backend = backend_from_args(args)
    policy_path = None if args.policy == "none" else Path(args.policy)
    if policy_path is not None and not policy_path.is_file():
        raise SystemExit(f"policy file {policy_path} not found")
    t0 = time.time()
    entries = [("pid_baseline", None)] + ([(policy_path.parent.name, str(policy_path.resolve()))] if policy_path
                                          else [])
    # a learned policy's job carries the hash of the files it loads: a model retrained at the same path is a new job
    digest = {path: file_digest(*policy_files(path)) for _, path in entries if path is not None}
    jobs = [{"key": job_key(label, f"{h:g}h"), "label": label, "policy": path, "hours": h,
             "wear": dataclasses.asdict(wear), "friction_model": args.friction_model, "episodes": args.episodes,
             "seed": args.seed, **({"sha256": digest[path]} if path is not None else {})}
            for label, path in entries for h in args.hours]

    def line(job, r):
        print(f"{job['label']:14s} {job['hours']:6g} h  factor {r['factor']:.3f}  success {r['successes']}/{r['n']}  "
              f"cycle {r['cycle_time_s']:.2f} s  error {1e3 * r['placement_error_m']:.1f} mm", flush=True)

    done = run_jobs(checkpoint_job, jobs, backend=backend, out_dir=args.jobs_dir, desc="wear study", on_result=line)
    results: dict = {}
    for job, r in zip(jobs, done):
        results.setdefault(job["label"], []).append(r)
    command = "python eval/wear_study.py " + " ".join(sys.argv[1:] if argv is None else argv)
    text = markdown(results, args, wear, command.strip(), time.time() - t0)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, text)
    print(f"wrote {out}")
    return results


if __name__ == "__main__":
    main()
