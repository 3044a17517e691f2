"""Benchmark: the job runner's speed-up on Ray against serial, its per-job overhead, and an estimate for
clusters, in one run.

Two studies, each run serially and then as Ray tasks on a local Ray with ``--workers`` CPUs (default 2),
through the same job functions the commands use (``huminitive_env.jobs.run_jobs``):

* ``evaluate``: ``eval/evaluate.py``'s grid (``run_job``): the PID baseline and the shipped residual policy
  x egg, tomato x the first ``--eval-conditions`` conditions of ``--robustness`` (default all 7: nominal,
  friction, pads and both at x0.7 and x1.3: 28 jobs), ``--episodes`` episodes per job (default 2), submitted
  longest first as ``eval/evaluate.py`` does (``evaluate.job_cost``: the residual policy's jobs first), and
  once more on Ray in the given order for comparison (``evaluate_given_order``; ``--no-order-compare`` skips
  it). Before, 12 jobs of 4 episodes in the given order: their lengths differ up to 2x (the residual
  policy's first job in a process imports torch), and a long job started last ran alone at the end
  (1.44-1.96x in three runs);
* ``identify``: ``eval/identify_study.py``'s cases (``run_case``): every library effect hidden once plus
  the clean data (arm and grasp rig), ``--study-seeds`` seeds at noise x1 (default 3: 57 jobs; with one seed,
  19 jobs on 2 workers leave the last round with one job and about 3 % of the run idle on one core, and the
  two jobs that run side by side each take about 15 % longer than alone on this machine), ``--duration`` s logs.

Reported per study: serial wall time, Ray wall time without and with the local Ray's start-up, the
speed-ups, and that every job's result is the same as the serial one (wall-clock fields aside). Then the
Ray path's per-job overhead: ``--tiny`` jobs that return at once, their wall time per job on Ray minus
serially (throughput cost), and the round trip of one job. Last, from the measured mean and longest job
time of the identification study and that overhead, the study's estimated time on 10 and 100 nodes.

    python bench/bench_parallel.py                        # ~10-15 min on 2 cores
    python bench/bench_parallel.py --episodes 1 --study-seeds 1 --json bench.json
    python bench/bench_parallel.py --eval-conditions 3 --episodes 4     # the 12-job slice measured before

The machine is measured as it is: another process's load slows the Ray run more than the serial one (it
needs both cores), so record the load with the numbers.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "eval"))
os.environ.setdefault("MUJOCO_GL", "egl")

WALL_CLOCK_KEYS = ("seconds",)


def _strip(x):
    if isinstance(x, dict):
        return {k: _strip(v) for k, v in x.items() if k not in WALL_CLOCK_KEYS}
    if isinstance(x, list):
        return [_strip(v) for v in x]
    return x


def evaluate_jobs(episodes: int, n_conditions: int = 7) -> tuple:
    """(job function, jobs, cost function) of the evaluation grid: baseline and residual policy x egg, tomato x the
    first ``n_conditions`` robustness conditions (in evaluate.py's order) x ``episodes`` episodes per job."""
    import evaluate

    from huminitive_env.jobs import job_key

    entries = [("pid_baseline", None)] + [(s["label"], s) for s in evaluate.shipped_policies()
                                          if s["label"] == "ppo_residual"]
    conds = evaluate.conditions(True, [0.7, 1.3])[:n_conditions]
    jobs = [{"key": job_key(c["name"], label, obj), "label": label, "policy": spec, "object": obj, "condition": c,
             "seed": 1000, "episodes": episodes} for c in conds for label, spec in entries for obj in ("egg", "tomato")]
    return evaluate.run_job, jobs, evaluate.job_cost


def identify_jobs(seeds: int, duration: float) -> tuple:
    import identify_study

    from huminitive_env.identify.diagnose import DEFAULT_CANDIDATES
    from huminitive_env.jobs import job_key

    names = list(DEFAULT_CANDIDATES) + ["none", "none_grasp"]
    jobs = [{"key": job_key(n, "noise1.0", f"seed{100 + k}"), "effect": n, "noise": 1.0, "seed": 100 + k,
             "duration_s": duration} for k in range(seeds) for n in names]
    return identify_study.run_case, jobs, None


def tiny(job: dict) -> dict:
    return {"seed": job["seed"]}


def _timed(fn, jobs, folder: Path, backend=None, cost=None):
    """``run_jobs`` on ``backend`` (None: serial) with the ``cost`` estimate (None: the given order) and its wall
    time [s]."""
    from huminitive_env.jobs import run_jobs

    t0 = time.perf_counter()
    res = run_jobs(fn, jobs, backend=backend, out_dir=folder, progress=False, cost=cost)
    return res, time.perf_counter() - t0


def _job_seconds(folder: Path) -> list[float]:
    return [json.loads(p.read_text())["meta"]["seconds"] for p in sorted(folder.glob("*.json"))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=2, help="CPUs of the local Ray (default 2)")
    ap.add_argument("--episodes", type=int, default=2, help="episodes per evaluation job (default 2)")
    ap.add_argument("--eval-conditions", type=int, default=7, choices=range(1, 8), metavar="N",
                    help="robustness conditions of the evaluation grid, 1-7 (default 7: 28 jobs)")
    ap.add_argument("--no-order-compare", action="store_true",
                    help="skip the evaluation grid's extra Ray run in the given order (not longest first)")
    ap.add_argument("--study-seeds", type=int, default=3, help="seeds of the identification study (default 3)")
    ap.add_argument("--duration", type=float, default=8.0, help="identification log length [s] (default 8)")
    ap.add_argument("--tiny", type=int, default=200, help="jobs of the overhead measurement (default 200)")
    ap.add_argument("--estimate-jobs", type=int, default=136,
                    help="jobs of the study to estimate for clusters (default 136, the size issue 15 names)")
    ap.add_argument("--only", default="evaluate,identify", help="studies to run (default evaluate,identify)")
    ap.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    args = ap.parse_args(argv)
    import tempfile

    import ray

    from huminitive_env.jobs import Backend, init_ray, run_jobs

    backend = Backend("ray", workers=args.workers)
    tmp = Path(tempfile.mkdtemp(prefix="bench_parallel_"))
    out: dict = {"workers": args.workers, "cpus": os.cpu_count(), "loadavg_start": os.getloadavg(), "studies": {}}
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the start", flush=True)

    t0 = time.perf_counter()
    init_ray(backend)
    startup = time.perf_counter() - t0
    ray.shutdown()
    out["ray_startup_s"] = startup
    print(f"local Ray start-up ({args.workers} CPUs): {startup:.1f} s", flush=True)

    studies = {"evaluate": lambda: evaluate_jobs(args.episodes, args.eval_conditions),
               "identify": lambda: identify_jobs(args.study_seeds, args.duration)}
    for name in [s for s in args.only.split(",") if s]:
        fn, jobs, cost = studies[name]()
        ser, t_ser = _timed(fn, jobs, tmp / f"{name}_serial")
        secs = _job_seconds(tmp / f"{name}_serial")
        runs = [(name, cost)] + ([(f"{name}_given_order", None)] if cost is not None and not args.no_order_compare
                                 else [])
        for label, order in runs:
            t1 = time.perf_counter()
            init_ray(backend)
            t_start = time.perf_counter() - t1
            try:
                par, t_ray = _timed(fn, jobs, tmp / f"{label}_ray", backend, cost=order)
            finally:
                ray.shutdown()
            same = _strip(par) == _strip(ser)
            row = {"jobs": len(jobs), "serial_s": t_ser, "ray_s": t_ray, "ray_startup_s": t_start,
                   "speedup": t_ser / t_ray, "speedup_with_startup": t_ser / (t_ray + t_start),
                   "job_mean_s": sum(secs) / len(secs), "job_max_s": max(secs), "same_results": same,
                   "order": "longest_first" if order is not None else "given"}
            out["studies"][label] = row
            print(f"{label:9s} {len(jobs):4d} jobs ({row['order'].replace('_', ' ')}): serial {t_ser:7.1f} s, Ray "
                  f"{t_ray:7.1f} s (+{t_start:.1f} s start-up) -> speed-up {row['speedup']:.2f}x "
                  f"({row['speedup_with_startup']:.2f}x with start-up); job mean {row['job_mean_s']:.2f} s, longest "
                  f"{row['job_max_s']:.2f} s; results identical: {same}", flush=True)

    jobs = [{"key": f"t{i}", "seed": i} for i in range(args.tiny)]
    t1 = time.perf_counter()
    run_jobs(tiny, jobs, progress=False)
    t_ser = time.perf_counter() - t1
    init_ray(backend)
    try:
        run_jobs(tiny, jobs[:4], backend=backend, progress=False)  # workers started
        t1 = time.perf_counter()
        run_jobs(tiny, jobs, backend=backend, progress=False)
        t_ray = time.perf_counter() - t1
        lat = []
        for i in range(5):
            t1 = time.perf_counter()
            run_jobs(tiny, jobs[i:i + 1], backend=backend, progress=False)
            lat.append(time.perf_counter() - t1)
    finally:
        ray.shutdown()
    per_job = (t_ray - t_ser) / args.tiny
    latency = sorted(lat)[len(lat) // 2]
    out["overhead"] = {"tiny_jobs": args.tiny, "serial_s": t_ser, "ray_s": t_ray, "per_job_s": per_job,
                       "one_job_round_trip_s": latency}
    print(f"Ray overhead: {args.tiny} empty jobs in {t_ray:.2f} s on Ray vs {t_ser:.3f} s serially: "
          f"{1e3 * per_job:.1f} ms per job at {args.workers} workers; one job's round trip {1e3 * latency:.0f} ms "
          "(median of 5)", flush=True)

    study = out["studies"].get("identify")
    if study:
        n_full = args.estimate_jobs
        out["estimate"] = {}
        print(f"estimate for the {n_full}-run identification study (job mean {study['job_mean_s']:.2f} s here, "
              f"longest {study['job_max_s']:.2f} s, overhead {1e3 * per_job:.1f} ms per job x CPUs "
              f"{args.workers}, start-up {startup:.0f} s):")
        for nodes in (1, 10, 100):
            cpus = 2 * nodes
            # one core's share of the jobs; no better than the longest job; plus the start-up
            busy = math.ceil(n_full / cpus) * (study["job_mean_s"] + per_job * args.workers)
            t = startup + max(busy, study["job_max_s"])
            out["estimate"][f"{nodes}_nodes"] = {"cpus": cpus, "seconds": t}
            print(f"  {nodes:3d} nodes x 2 cores: {t:6.0f} s  (serial here: {n_full * study['job_mean_s']:.0f} s)")
    out["loadavg_end"] = os.getloadavg()
    if args.json:
        from huminitive_env.atomic import write_text_atomic

        write_text_atomic(args.json, json.dumps(out, indent=2) + "\n")
    import shutil

    shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
