"""Speed of the identification loop (issue target: diagnose on 30 s of 500 Hz four-joint data
under 10 s, a full refit under 60 s, on this 2-core machine; 7-DOF target: diagnose on 30 s of
500 Hz data of a 7-joint arm in <= 20 s).

    PYTHONPATH=. python bench/bench_identify.py            # 30 s data + scaling table + 7-DOF case
    PYTHONPATH=. python bench/bench_identify.py --json out.json --lengths 5,10,20,30
    PYTHONPATH=. python bench/bench_identify.py --only-7dof               # the 7-DOF case alone
    PYTHONPATH=. python bench/bench_identify.py --only-7dof --blas-threads 1

Times (wall clock, one process):
* ``make-data`` -- simulate truth = built-in arm + hidden coulomb + payload;
* ``diagnose`` -- bundle (inverse dynamics + derivatives) and every library candidate (the grasp
  ones are skipped on the arm);
* ``refit`` -- the full refit: every parameter of the model rigid body + coulomb + payload
  fitted together (``refit_existing=True``);
* ``closed-loop replay`` -- one simulation through the PID (the "compare" mode);
* how diagnose's time grows with the length of the data;
* the 7-DOF case: ``huminitive-id make-data --model eval/generalization/robots/panda7.xml
  --hidden coulomb --duration 30 --rate 500 --seed SEED`` (the Franka Emika Panda with Gaz et al.
  2019 link dynamics), run as a subprocess of this interpreter, then ``diagnose`` on it through the
  Python API, wall and CPU time of this process (CPU above wall: more than one thread busy, e.g.
  BLAS threads), with the per-candidate seconds.

``--blas-threads N`` sets OPENBLAS_NUM_THREADS / OMP_NUM_THREADS / MKL_NUM_THREADS before numpy is
imported (and for the make-data subprocess); by default the environment is left as it is.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PANDA7 = os.path.join(ROOT, "eval", "generalization", "robots", "panda7.xml")
GOAL_7DOF_S = 20.0
BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def bench_4joint(args, res) -> None:
    import numpy as np

    from huminitive_env.identify import Model, diagnose, fit, make_data
    from huminitive_env.identify.compare import closed_loop_replay

    t = time.perf_counter()
    meas, ans, truth = make_data("coulomb,payload", seed=args.seed, duration_s=args.duration)
    res["make_data_s"] = time.perf_counter() - t
    nominal = Model()
    t = time.perf_counter()
    d = diagnose(meas, nominal)
    res["diagnose_s"] = time.perf_counter() - t
    res["diagnose_verdict"] = d.message
    model = nominal.plus(truth.get("coulomb").with_values({"torque_nm": 0.05})).plus(
        truth.get("payload").with_values({"mass_kg": 0.0}))
    t = time.perf_counter()
    out = fit(meas, model, [], refit_existing=True)
    res["refit_s"] = time.perf_counter() - t
    res["refit_params"] = out.parameters()
    t = time.perf_counter()
    closed_loop_replay(out.model, meas)
    res["closed_loop_replay_s"] = time.perf_counter() - t
    print(f"{args.duration:g} s of {meas.sample_rate_hz:g} Hz {len(meas.joints)}-joint data ({os.cpu_count()} cpus)")
    print(f"  make-data          {res['make_data_s']:6.2f} s")
    print(f"  diagnose           {res['diagnose_s']:6.2f} s   (target < 10 s)   -> {d.message[:70]}")
    print(f"  full refit         {res['refit_s']:6.2f} s   (target < 60 s)")
    print(f"  closed-loop replay {res['closed_loop_replay_s']:6.2f} s")
    rows = []
    for L in [float(x) for x in args.lengths.split(",") if x.strip()]:
        m = meas.slice(0, int(round(L / meas.dt)))
        t = time.perf_counter()
        diagnose(m, nominal)
        dt_ = time.perf_counter() - t
        rows.append({"length_s": L, "samples": m.n, "diagnose_s": dt_})
    res["scaling"] = rows
    print("  diagnose vs data length:")
    print("    length [s]  samples  time [s]  time per 10 s of data [s]")
    for r in rows:
        print(f"    {r['length_s']:10g}  {r['samples']:7d}  {r['diagnose_s']:8.2f}  {10 * r['diagnose_s'] / r['length_s']:8.2f}")
    if len(rows) >= 2:
        x = np.log([r["samples"] for r in rows])
        y = np.log([r["diagnose_s"] for r in rows])
        slope = float(np.polyfit(x, y, 1)[0])
        res["scaling_exponent"] = slope
        print(f"    time ~ samples^{slope:.2f}")


def bench_7dof(args, res) -> None:
    """make-data (CLI, subprocess) on the 7-DOF Panda, then diagnose (Python API) timed."""
    from huminitive_env.identify import Measurement, Model, diagnose

    model_path = os.path.abspath(args.model_7dof)  # the make-data child runs in the repo root
    out = {"model": model_path, "duration_s": args.duration_7dof, "rate_hz": args.rate_7dof, "seed": args.seed,
           "hidden": "coulomb", "goal_s": GOAL_7DOF_S,
           "blas_threads": {v: os.environ.get(v) for v in BLAS_VARS}}
    res["7dof"] = out
    with tempfile.TemporaryDirectory(prefix="bench_identify_7dof_") as tmp:
        csv = os.path.join(tmp, "panda7.csv")
        cmd = [sys.executable, "-m", "huminitive_env.identify.cli", "make-data", "--model", model_path,
               "--hidden", "coulomb", "--duration", f"{args.duration_7dof:g}", "--rate", f"{args.rate_7dof:g}",
               "--seed", str(args.seed), "--out", csv]
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([ROOT] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
        t = time.perf_counter()
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        out["make_data_s"] = time.perf_counter() - t
        if proc.returncode != 0:
            out["make_data_error"] = proc.stderr[-4000:]
            print(f"7-DOF case: make-data failed (exit {proc.returncode}):\n{proc.stderr}", file=sys.stderr)
            raise SystemExit(1)
        meas = Measurement.load(csv)
        model = Model(model_path, joints=meas.joints)
        t, c = time.perf_counter(), time.process_time()
        d = diagnose(meas, model)
        out["diagnose_s"] = time.perf_counter() - t
        out["diagnose_cpu_s"] = time.process_time() - c
    out["samples"] = int(meas.n)
    out["joints"] = list(meas.joints)
    out["diagnose_verdict"] = d.verdict
    out["diagnose_message"] = d.message
    out["meets_goal"] = bool(out["diagnose_s"] <= GOAL_7DOF_S)
    out["candidates_s"] = {f"{c.action} {c.effect}": c.seconds for c in d.candidates}
    out["candidates_total_s"] = float(sum(c.seconds for c in d.candidates))
    blas = ", ".join(f"{k}={v}" for k, v in out["blas_threads"].items() if v is not None) or "BLAS threads: default"
    print(f"7-DOF: {args.duration_7dof:g} s of {meas.sample_rate_hz:g} Hz {len(meas.joints)}-joint data, "
          f"{model_path}, hidden coulomb ({os.cpu_count()} cpus; {blas})")
    print(f"  make-data (CLI)    {out['make_data_s']:6.2f} s")
    print(f"  diagnose           {out['diagnose_s']:6.2f} s   (goal <= {GOAL_7DOF_S:g} s on 2 cores: "
          f"{'met' if out['meets_goal'] else 'NOT met'})   cpu {out['diagnose_cpu_s']:.2f} s")
    print(f"    verdict {d.verdict}: {d.message[:100]}")
    print(f"    candidates {out['candidates_total_s']:.2f} s (fit + score each); the rest (bundle, simulation checks, "
          f"drift, structure) {out['diagnose_s'] - out['candidates_total_s']:.2f} s")
    for c in sorted(d.candidates, key=lambda c: -c.seconds)[:6]:
        print(f"      {c.action:6s} {c.effect:14s} {c.seconds:6.2f} s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--lengths", default="5,10,20,30", help="data lengths [s] for the scaling table")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON (atomically)")
    ap.add_argument("--only-7dof", action="store_true", help="run the 7-DOF case only")
    ap.add_argument("--skip-7dof", action="store_true", help="leave the 7-DOF case out")
    ap.add_argument("--model-7dof", default=PANDA7, help=f"7-joint MJCF (default {PANDA7}, relative to the repo)")
    ap.add_argument("--duration-7dof", type=float, default=30.0)
    ap.add_argument("--rate-7dof", type=float, default=500.0)
    ap.add_argument("--blas-threads", type=int, metavar="N",
                    help="set OPENBLAS/OMP/MKL_NUM_THREADS=N before numpy is imported (default: environment)")
    args = ap.parse_args(argv)
    if args.only_7dof and args.skip_7dof:
        ap.error("--only-7dof and --skip-7dof exclude each other")
    if args.blas_threads is not None:
        if "numpy" in sys.modules:
            print("warning: numpy is already imported; --blas-threads applies to the make-data subprocess only",
                  file=sys.stderr)
        for v in BLAS_VARS:
            os.environ[v] = str(args.blas_threads)

    res = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0], "platform": platform.platform()}}
    if not args.only_7dof:
        bench_4joint(args, res)
    if not args.skip_7dof:
        bench_7dof(args, res)
    if args.json:
        from huminitive_env.atomic import write_text_atomic

        write_text_atomic(args.json, json.dumps(res, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
