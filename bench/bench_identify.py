"""Speed of the identification loop (issue target: diagnose on 30 s of 500 Hz four-joint data
under 10 s, a full refit under 60 s, on this 2-core machine).

    PYTHONPATH=. python bench/bench_identify.py            # 30 s data + scaling table
    PYTHONPATH=. python bench/bench_identify.py --json out.json --lengths 5,10,20,30

Times (wall clock, one process):
* ``make-data`` -- simulate truth = built-in arm + hidden coulomb + payload;
* ``diagnose`` -- bundle (inverse dynamics + derivatives) and every library candidate (the grasp
  ones are skipped on the arm);
* ``refit`` -- the full refit: every parameter of the model rigid body + coulomb + payload
  fitted together (``refit_existing=True``);
* ``closed-loop replay`` -- one simulation through the PID (the "compare" mode);
* how diagnose's time grows with the length of the data.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--lengths", default="5,10,20,30", help="data lengths [s] for the scaling table")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON (atomically)")
    args = ap.parse_args(argv)

    from huminitive_env.identify import Model, diagnose, fit, make_data
    from huminitive_env.identify.compare import closed_loop_replay

    res = {"machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0], "platform": platform.platform()}}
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
    if args.json:
        from huminitive_env.atomic import write_text_atomic

        write_text_atomic(args.json, json.dumps(res, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
