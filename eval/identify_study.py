"""Randomised study of ``diagnose``: top-1 rate, false positives, parameter error.

For every seed, every library effect is hidden once (values drawn at random from its truth
range, seeded) and the data also once with no hidden effect, at each noise level. Arm effects
are hidden in the built-in arm; the grasp effects (contact_friction, pad_viscoelastic) in the
grasp rig (``builtin:huminitive_grasp_rig``), whose no-effect data is the row "none (grasp
rig)". Recorded:

* top-1 -- the hidden effect is the first candidate and accepted;
* false positive -- on data with no hidden effect, some candidate is accepted;
* parameter error -- after ``fit`` with the hidden effect, the median relative error of its
  parameters over the joints where they are identifiable.

    PYTHONPATH=. python eval/identify_study.py                       # 3 seeds, 2 noise levels, 8 s
    PYTHONPATH=. python eval/identify_study.py --seeds 10 --duration 10 --noise 0.5,1,2,4 --json study.json
    PYTHONPATH=. python eval/identify_study.py --ray --workers 2 --jobs-dir runs/study_jobs   # Ray tasks, resumable

Every (effect, noise level, seed) is one job (``huminitive_env.jobs``): serial by default, ``--workers
N`` local processes, ``--ray`` / ``--ray-address ADDR`` Ray tasks, the same rows on each; with
``--jobs-dir`` a rerun skips the finished cases.

Prints a markdown table (one row per effect, columns per noise level) for the README.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

try:
    import huminitive_env  # noqa: F401
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(Path(__file__).resolve().parents[1]),
                                                             os.environ.get("PYTHONPATH")]))

from huminitive_env.jobs import add_backend_arguments, backend_from_args, job_key, run_jobs  # noqa: E402


GRASP_EFFECTS = {"contact_friction", "pad_viscoelastic"}


def run_case(job: dict) -> dict:
    """One study case ``{"effect", "noise", "seed", "duration_s"}``: make the data, diagnose, fit; its row."""
    from huminitive_env.identify import Coulomb, Model, diagnose, fit, make_data
    from huminitive_env.identify.grasp_data import GRASP_NOISE
    from huminitive_env.identify.grasp_rig import grasp_rig_model
    from huminitive_env.identify.makedata import Noise

    def scaled(base, lvl):
        return Noise(counts_per_rev=int(base.counts_per_rev / lvl), position_noise_rad=base.position_noise_rad * lvl,
                     torque_noise_nm=base.torque_noise_nm * lvl)

    name, lvl, seed = job["effect"], job["noise"], job["seed"]
    grasp = name in GRASP_EFFECTS or name == "none_grasp"
    hidden = "none" if name.startswith("none") else name
    if grasp:
        nominal, noise = grasp_rig_model("none"), scaled(GRASP_NOISE, lvl)
    else:
        nominal = Model(effects=[Coulomb(torque_nm=0.1)]) if name == "stribeck" else Model()
        noise = scaled(Noise(), lvl)
    try:
        meas, ans, truth = make_data(hidden, seed=seed, duration_s=job["duration_s"], nominal=nominal, noise=noise)
    except ValueError as exc:
        return {"effect": name, "noise": lvl, "seed": seed, "error": str(exc)}
    d = diagnose(meas, nominal)
    top = d.candidates[0] if d.candidates else None
    row = {"effect": name, "noise": lvl, "seed": seed, "verdict": d.verdict,
           "top": top.effect if top else None, "top_accepted": bool(top and top.accepted),
           "seconds": d.seconds}
    if hidden == "none":
        row["false_positive"] = any(c.accepted for c in d.candidates)
    else:
        row["top1"] = bool(top and top.effect == name and top.accepted)
        out = fit(meas, nominal, [name])
        ef, et = out.model.get(name), truth.get(name)
        errs = []
        names = out.result.names
        k_ = 0
        for p in et.params:
            a, b = np.atleast_1d(ef.values[p.name]), np.atleast_1d(et.values[p.name])
            for i in range(len(b)):
                nm = names[k_]
                k_ += 1
                if nm in out.result.unidentifiable or abs(b[i]) < 1e-12:
                    continue
                errs.append(abs(a[i] - b[i]) / abs(b[i]))
        row["median_rel_param_error"] = float(np.median(errs)) if errs else None
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--first-seed", type=int, default=100)
    ap.add_argument("--duration", type=float, default=8.0)
    ap.add_argument("--noise", default="1,4", help="noise multipliers of the default noise (position noise, "
                    "torque ripple; the encoder resolution divides by it)")
    ap.add_argument("--effects", default=None, help="comma-separated subset (default: the whole library)")
    ap.add_argument("--json", metavar="FILE")
    add_backend_arguments(ap)
    args = ap.parse_args(argv)
    backend = backend_from_args(args)

    from huminitive_env.identify.diagnose import DEFAULT_CANDIDATES

    effects = args.effects.split(",") if args.effects else list(DEFAULT_CANDIDATES)
    nones = (["none"] if set(effects) - GRASP_EFFECTS else []) + (["none_grasp"] if set(effects) & GRASP_EFFECTS
                                                                    else [])
    levels = [float(x) for x in args.noise.split(",")]
    t0 = time.perf_counter()
    jobs = [{"key": job_key(name, f"noise{lvl!r}", f"seed{args.first_seed + k}"), "effect": name, "noise": lvl,
             "seed": args.first_seed + k, "duration_s": args.duration}
            for lvl in levels for k in range(args.seeds) for name in effects + nones]

    def line(job, row):
        if "error" not in row:
            print(json.dumps(row), flush=True)

    rows = run_jobs(run_case, jobs, backend=backend, out_dir=args.jobs_dir, desc="identify study", on_result=line)
    summary = {}
    for name in effects + nones:
        for lvl in levels:
            sel = [r for r in rows if r["effect"] == name and r["noise"] == lvl and "error" not in r]
            if not sel:
                continue
            if name.startswith("none"):
                summary[(name, lvl)] = {"false_positive_rate": float(np.mean([r["false_positive"] for r in sel])),
                                        "n": len(sel)}
            else:
                pe = [r["median_rel_param_error"] for r in sel if r.get("median_rel_param_error") is not None]
                summary[(name, lvl)] = {"top1_rate": float(np.mean([r["top1"] for r in sel])),
                                        "median_param_error": float(np.median(pe)) if pe else None, "n": len(sel)}
    print()
    print(f"Randomised study: {args.seeds} seeds x {len(effects)} effects + none, {args.duration:g} s at 500 Hz, "
          f"noise x {levels}; {time.perf_counter() - t0:.0f} s")
    print()
    head = "| hidden effect | " + " | ".join(f"noise x{l:g}: top-1 / param. error" for l in levels) + " |"
    print(head)
    print("|" + "---|" * (len(levels) + 1))
    for name in effects:
        cells = []
        for lvl in levels:
            s = summary.get((name, lvl))
            if s is None:
                cells.append("-")
            else:
                pe = "-" if s["median_param_error"] is None else f"{100 * s['median_param_error']:.1f} %"
                cells.append(f"{100 * s['top1_rate']:.0f} % / {pe}")
        print(f"| {name} | " + " | ".join(cells) + " |")
    for name, label in (("none", "none (false positives)"), ("none_grasp", "none, grasp rig (false positives)")):
        if name not in nones:
            continue
        cells = []
        for lvl in levels:
            s = summary.get((name, lvl))
            cells.append("-" if s is None else f"{100 * s['false_positive_rate']:.0f} %")
        print(f"| {label} | " + " | ".join(cells) + " |")
    if args.json:
        from huminitive_env.atomic import write_text_atomic

        write_text_atomic(args.json, json.dumps({"rows": rows, "summary": {f"{k[0]}@{k[1]}": v
                                                                          for k, v in summary.items()}},
                                                indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
