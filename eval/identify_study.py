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

Prints a markdown table (one row per effect, columns per noise level) for the README.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--first-seed", type=int, default=100)
    ap.add_argument("--duration", type=float, default=8.0)
    ap.add_argument("--noise", default="1,4", help="noise multipliers of the default noise (position noise, "
                    "torque ripple; the encoder resolution divides by it)")
    ap.add_argument("--effects", default=None, help="comma-separated subset (default: the whole library)")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)

    from huminitive_env.identify import Coulomb, Model, diagnose, fit, make_data
    from huminitive_env.identify.diagnose import DEFAULT_CANDIDATES
    from huminitive_env.identify.grasp_data import GRASP_NOISE
    from huminitive_env.identify.grasp_rig import grasp_rig_model
    from huminitive_env.identify.makedata import Noise

    grasp_effects = {"contact_friction", "pad_viscoelastic"}

    def scaled(base, lvl):
        return Noise(counts_per_rev=int(base.counts_per_rev / lvl), position_noise_rad=base.position_noise_rad * lvl,
                     torque_noise_nm=base.torque_noise_nm * lvl)

    effects = args.effects.split(",") if args.effects else list(DEFAULT_CANDIDATES)
    nones = (["none"] if set(effects) - grasp_effects else []) + (["none_grasp"] if set(effects) & grasp_effects
                                                                    else [])
    levels = [float(x) for x in args.noise.split(",")]
    base = Noise()
    rows = []
    t0 = time.perf_counter()
    for lvl in levels:
        for k in range(args.seeds):
            seed = args.first_seed + k
            for name in effects + nones:
                grasp = name in grasp_effects or name == "none_grasp"
                hidden = "none" if name.startswith("none") else name
                if grasp:
                    nominal, noise = grasp_rig_model("none"), scaled(GRASP_NOISE, lvl)
                else:
                    nominal = Model(effects=[Coulomb(torque_nm=0.1)]) if name == "stribeck" else Model()
                    noise = scaled(base, lvl)
                try:
                    meas, ans, truth = make_data(hidden, seed=seed, duration_s=args.duration, nominal=nominal,
                                                 noise=noise)
                except ValueError as exc:
                    rows.append({"effect": name, "noise": lvl, "seed": seed, "error": str(exc)})
                    continue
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
                rows.append(row)
                print(json.dumps(row), flush=True)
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
