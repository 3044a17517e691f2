"""``huminitive-id``: model vs measurement on the command line.

    huminitive-id effects [--json]
    huminitive-id make-data --hidden NAME[,NAME] --seed S --out run.csv [--duration 30]
    huminitive-id compare run.csv [--model robot.xml] [--nominal model.json] [--json]
    huminitive-id diagnose run.csv [--nominal model.json] [--json]
    huminitive-id fit run.csv --add NAME[,NAME] --out identified.json [--json]   (or --auto)
    huminitive-id report run.csv --out report.html [--json]

Every command refuses malformed input with one line on stderr naming the file, column and
row (exit code 2) and writes nothing; with ``--json`` the error is also printed as
``{"error": "..."}`` on stdout.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence


__all__ = ["main", "build_parser"]


def _json_default(o):
    """numpy values as JSON (huminitive_env.identify.io's rules); anything else as its string."""
    from huminitive_env.identify.io import _json_default as numpy_json

    try:
        return numpy_json(o)
    except TypeError:
        return str(o)


def _dumps(obj) -> str:
    """Strict JSON (no NaN/Infinity: non-finite numbers are null)."""
    from huminitive_env.identify.io import dumps_json

    return dumps_json(obj, indent=2, default=_json_default)


def _note(args, text: str) -> None:
    """A note about the input (resampling, what a URDF import added): stderr in text mode, "notes" in --json."""
    args.__dict__.setdefault("_notes", []).append(text)
    if not getattr(args, "json", False):
        print(f"huminitive-id {getattr(args, 'command', '')}: note: {text}", file=sys.stderr)


def _emit(args, obj: dict, text: str) -> None:
    if getattr(args, "json", False):
        obj = dict(obj)
        if getattr(args, "_notes", None) and "notes" not in obj:
            obj["notes"] = list(args._notes)
        if getattr(args, "_resampling", None) is not None and "resampling" not in obj:
            obj["resampling"] = args._resampling
        print(_dumps(obj))
    else:
        print(text)


def _plugins(args):
    from huminitive_env.identify.effects import load_plugin

    for p in getattr(args, "plugin", None) or []:
        load_plugin(p)


def _load_model(args, joints=None, meta=None):
    from huminitive_env.identify.model import Model

    if getattr(args, "rig", None) == "grasp" and not args.model:
        from huminitive_env.identify.grasp_rig import GRASP_RIG

        args.model = GRASP_RIG
    if not args.model and not getattr(args, "nominal", None) and meta and str(meta.get("model", "")).startswith(
            "builtin:"):
        args.model = meta["model"]  # data generated on a built-in model (e.g. the grasp rig) name it

    if getattr(args, "nominal", None):
        m = Model.load(args.nominal, mjcf_override=args.model, plugins=args.plugin or (),
                       payload_body=getattr(args, "payload_body", None))
        if joints is not None and set(m.ctx.joints) != set(joints):
            raise ValueError(f"{args.nominal}: model joints {list(m.ctx.joints)} differ from the data's "
                             f"{list(joints)}")
    else:
        m = Model(mjcf=args.model, joints=joints, payload_body=getattr(args, "payload_body", None))
    for n in getattr(m.ctx, "notes", None) or []:
        _note(args, n)
    return m


def _load(args):
    from huminitive_env.identify.io import load_measurements

    _plugins(args)
    meas = load_measurements(args.data, resample_hz=getattr(args, "resample", None),
                            max_gap_s=getattr(args, "max_gap_s", None))
    if meas.resampling is not None:
        args._resampling = meas.resampling
        _note(args, meas.resampling["note"])
    model = _load_model(args, meas.joints, meas.meta)
    return meas, model


def _common(p, data=True):
    if data:
        p.add_argument("data", nargs="+", help="measurement CSV(s) (each with its sidecar .json next to it), folders "
                       "of them or glob patterns: several runs of one robot are analysed together, whole runs held out")
        p.add_argument("--resample", type=float, metavar="HZ", default=None, help="put a log with non-uniform time "
                       "stamps on a uniform HZ grid (linear interpolation of every column; default: the sidecar's "
                       "resample_hz, else the file must be uniform); the gaps bridged are reported")
        p.add_argument("--max-gap-s", type=float, metavar="S", default=None, help="with --resample: longer gaps "
                       "are not interpolated, the run is split there and the longest part kept (default: 5 nominal "
                       "sample periods)")
    p.add_argument("--model", metavar="ROBOT.xml", help="the nominal MJCF or URDF (default: the built-in arm); "
                   "joints and actuators are matched by name (a URDF without actuators gets a torque motor per "
                   "joint)")
    p.add_argument("--nominal", metavar="MODEL.json", help="a model file (MJCF + effects) as the starting model")
    p.add_argument("--plugin", action="append", metavar="FILE.py", help="Python file defining user effects "
                   "(repeatable)")
    p.add_argument("--rig", choices=("arm", "grasp"), default=None, help="built-in model: the arm (default) or "
                   "the grasp rig (builtin:huminitive_grasp_rig: pads pad_a/b/c + object lift, see docs/identify.md)")
    p.add_argument("--payload-body", metavar="NAME", default=None, help="the body the payload effect's mass and "
                   "first moment belong to (default: the body of the deepest identified joint); kept in the model "
                   "file")
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")


def _loss_arg(p) -> None:
    p.add_argument("--loss", choices=("auto", "soft_l1", "huber", "linear"), default="auto",
                   help="fit loss: auto (default) = robust soft-L1 when the residual is heavy-tailed (torque spikes), "
                   "else least squares")


# ----------------------------------------------------------------------------- commands
def cmd_effects(args) -> int:
    from huminitive_env.identify.effects import effect_table

    _plugins(args)
    table = effect_table()
    lines = []
    for e in table:
        ps = ", ".join(f"{p['name']} [{p['unit']}] in [{p['lower']:g}, {p['upper']:g}]"
                       + ("" if p["per_joint"] else " (shared)") for p in e["parameters"])
        lines.append(f"{e['name']:14s} ({e['kind']}) {e['description']}\n{'':16s}parameters: {ps}\n"
                     f"{'':16s}signature: {e['signature']}")
    _emit(args, {"effects": table}, "\n".join(lines))
    return 0


def cmd_make_data(args) -> int:
    from huminitive_env.identify.io import answer_path
    from huminitive_env.identify.makedata import Noise, make_data

    _plugins(args)
    out = Path(args.out)
    if out.suffix.lower() != ".csv":
        raise ValueError(f"--out {out}: the measurement file must end in .csv")
    nominal = _load_model(args)
    given = {k: v for k, v in (("counts_per_rev", args.counts_per_rev), ("position_noise_rad", args.position_noise),
                               ("torque_noise_nm", args.torque_noise)) if v is not None}
    noise = None  # the model's default sensing (the grasp rig: 1 um linear encoders)
    if given:
        from dataclasses import replace

        from huminitive_env.identify.grasp_data import grasp_collection

        noise = replace(grasp_collection(nominal)[2] or Noise(), **given)
    meas, answer, truth = make_data(args.hidden, seed=args.seed, duration_s=args.duration, nominal=nominal,
                                    rate_hz=args.rate, input=args.input, noise=noise, amplitude_rad=args.amplitude)
    ans = Path(args.answer) if args.answer else answer_path(out)
    meas.meta["answer_file"] = ans.name
    csv_p, side = meas.save(out, extra={ans: _dumps(answer) + "\n"})
    hidden = ", ".join(h["effect"] for h in answer["hidden"]) or "none"
    _emit(args, {"data": str(csv_p), "sidecar": str(side), "answer": str(ans), "samples": meas.n,
                 "duration_s": meas.duration_s, "joints": list(meas.joints), "input": meas.input},
          f"wrote {csv_p} ({meas.n} samples, {meas.duration_s:.1f} s, joints {', '.join(meas.joints)}), "
          f"sidecar {side}; the answer (hidden: {hidden}) is in {ans}")
    return 0


def cmd_compare(args) -> int:
    from huminitive_env.identify.compare import compare

    meas, model = _load(args)
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    comp = compare(meas, model, modes, window_s=args.window)
    lines = [f"model: {model.ctx.name}: {model.describe()}"]
    for mode, res in comp.modes.items():
        lines.append(f"{mode} ({res.quantity}, {res.unit}; {res.note}):")
        for j, pj in res.per_joint.items():
            lines.append(f"  {j:12s} fit {pj['fit_percent']:7.2f} %   RMSE {pj['rmse']:.4g}   max {pj['max_error']:.4g}")
    for k, why in comp.skipped.items():
        lines.append(f"{k}: skipped ({why})")
    _emit(args, comp.as_dict(), "\n".join(lines))
    return 0


def cmd_diagnose(args) -> int:
    from huminitive_env.identify.diagnose import diagnose

    meas, model = _load(args)
    cands = [c.strip() for c in args.candidates.split(",")] if args.candidates else None
    d = diagnose(meas, model, candidates=cands, min_reduction=args.min_reduction, loss=args.loss)
    lines = [d.message] + [f"warning: {w}" for w in d.warnings]
    if d.robust:
        o = d.robust.get("outliers_of_best") or {}
        lines.append(f"robust fit: {d.robust['why']}" + (f"; {o['count']} of {o['of_rows']} fit rows down-weighted, "
                                                         f"first at t = {', '.join(f'{x:.3g}' for x in o['first_at_t_s'][:5])} s"
                                                         if o.get("count") else ""))
    for k, why in d.skipped.items():
        lines.append(f"not tried: {k}: {why}")
    lines += ["", f"{'action':7s} {'effect':14s} {'removed':>8s} {'dBIC':>8s}  joints"]
    for c in d.candidates:
        lines.append(f"{c.action:7s} {c.effect:14s} {100 * c.heldout_error_reduction:7.1f}% {c.delta_bic:8.0f}  "
                     f"{','.join(c.joints)}{'  (accepted)' if c.accepted else ''}"
                     + (f"  (not accepted: {c.rejected_because[0]})" if c.rejected_because else ""))
    best = d.best
    if best is not None:
        lines.append("")
        lines.append(f"fitted {best.effect}:")
        for pname, v in best.params.items():
            ci = best.intervals.get(pname)
            if isinstance(v, dict):
                for j, x in v.items():
                    c = ci.get(j) if isinstance(ci, dict) else None
                    lines.append(f"  {pname}[{j}] = {x:.4g}" + (f"  (95 %: {c[0]:.4g} .. {c[1]:.4g})" if c else
                                                                  "  (not identifiable)"))
            else:
                lines.append(f"  {pname} = {v:.4g}" + (f"  (95 %: {ci[0]:.4g} .. {ci[1]:.4g})" if ci else ""))
        lines.append(f"  signature: {best.evidence['signature']}")
    lines.append("")
    lines.append("where the model fails:")
    for j, f in d.failure.items():
        lines.append(f"  {f['summary']}")
    if d.structure_text:
        lines.append("structure of the residual:")
        lines += [f"  {s}" for s in d.structure_text]
    lines.append(f"({d.seconds:.1f} s)")
    _emit(args, d.as_dict(), "\n".join(lines))
    return 0


def cmd_fit(args) -> int:
    from huminitive_env.identify.fit import fit, identify_loop

    meas, model = _load(args)
    if not args.auto and not args.add:
        raise ValueError("give --add NAME[,NAME] (effects to add) or --auto (diagnose-add-refit loop)")
    if args.auto:
        loop = identify_loop(meas, model, max_rounds=args.rounds, loss=args.loss)
        final, steps = loop.model, loop.ladder
        params = loop.fits[-1].parameters() if loop.fits else []
        added = loop.added
    else:
        from huminitive_env.identify.fit import ladder

        names = [a.strip() for a in args.add.split(",") if a.strip()]
        cur, models, params = model, [("nominal", model)], []
        for nm in names:
            out = fit(meas, cur, [nm], refit_existing=args.refit_existing or len(models) > 1, loss=args.loss)
            cur = out.model
            models.append((f"+{nm}", cur))
            params = out.parameters()
        final, steps, added = cur, ladder(meas, models), names
    if args.refine:
        from huminitive_env.identify.fit import ladder, refine_rollout

        ref = refine_rollout(meas, final, duration_s=args.refine_seconds)
        final, params = ref.model, ref.parameters()
        steps = steps + ladder(meas, [("rollout refit", final)])
    data = str(args.data[0]) if len(args.data) == 1 else [str(x) for x in args.data]
    extra = {"identified": {"data": data, "added": added, "ladder": [s.as_dict() for s in steps],
                            "parameters": params, "dropped": loop.dropped if args.auto else []}}
    if args.out:
        final.save(args.out, extra=extra)
    lines = [f"{'step':22s} {'held-out fit % (mean)':>22s}   per joint: fit %, torque RMSE [N m], simulated "
             f"motion RMSE [rad] (geometric mean over the windows)"]
    for s in steps:
        sim = s.sim_error_kept_by or {}
        lines.append(f"{s.label:22s} {s.mean_heldout_fit_percent:22.2f}   " +
                     "  ".join(f"{j} {v:.1f} / {s.heldout_rmse[j]:.3g}" +
                               (f" / {sim[j]:.3g}" if sim.get(j) is not None else "")
                               for j, v in s.heldout_fit_percent.items()))
    for dr in (loop.dropped if args.auto else []):
        lines.append(f"not kept: {dr['label']}: {'; '.join(dr['reasons'])}")
    lines.append("parameters:")
    for r in params:
        ci = r["ci95"]
        lines.append(f"  {r['effect']}.{r['parameter']}[{r['joint']}] = {r['value']:.4g} {r['unit']}" +
                     (f"  (95 %: {ci[0]:.4g} .. {ci[1]:.4g})" if ci else "  (not identifiable)") +
                     (f": seen only in combination with {', '.join(r['collinear_with'])}" if r.get("collinear_with")
                      else ""))
    if args.out:
        lines.append(f"wrote {args.out}")
    _emit(args, {"model_file": args.out, "model": final.to_dict(), **extra["identified"]}, "\n".join(lines))
    return 0


def cmd_report(args) -> int:
    from huminitive_env.identify.report import report

    meas, model = _load(args)
    out = report(meas, model, args.out, loop=not args.no_loop, max_rounds=args.rounds, figures=args.figures,
                 loss=args.loss)
    extra = f"; figures: {', '.join(out['figures'])}" if out["figures"] else ""
    _emit(args, out, f"wrote {out['report']} ({out['bytes'] // 1024} kB){extra}: {out['message']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="huminitive-id", description="Model vs measurement: compare, see where the "
                                "model fails, find the missing physical effect, add it, watch the error fall.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    s = sub.add_parser("effects", help="list the effect library", description="List the effect library: name, "
                       "parameters with units and bounds, description, residual signature.")
    s.add_argument("--plugin", action="append", metavar="FILE.py", help="also list user effects from FILE.py")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_effects)

    s = sub.add_parser("make-data", help="generate a measurement with hidden effects",
                       description="Simulate truth = nominal model + hidden effects on a Fourier excitation through "
                       "a PID, with encoder quantisation, position noise and torque ripple; write the measurement "
                       "(CSV + sidecar) and the answer to a separate file.")
    _common(s, data=False)
    s.add_argument("--hidden", default="none", help="NAME[,NAME]; NAME@joint+joint limits the joints; "
                   "NAME:param=value sets a value; 'random' picks one (seeded); 'none' (default)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", required=True, metavar="FILE.csv")
    s.add_argument("--answer", metavar="FILE.json", help="answer file (default FILE.answer.json)")
    s.add_argument("--duration", type=float, default=30.0, help="seconds (default 30)")
    s.add_argument("--rate", type=float, default=None, help="sample rate [Hz] (default: the MJCF's timestep)")
    s.add_argument("--input", choices=("setpoint", "torque"), default="setpoint",
                   help="log PID setpoints + command (default) or the torque only")
    s.add_argument("--amplitude", type=float, default=0.5, help="excitation amplitude [rad] (shrunk if needed)")
    s.add_argument("--counts-per-rev", type=int, default=None, help="encoder resolution (0: none; default 65536, "
                   "grasp rig: 2 pi / 1e-6, i.e. 1 um linear encoders)")
    s.add_argument("--position-noise", type=float, default=None, help="position noise [rad or m] (default 2e-5; "
                   "grasp rig 1e-6)")
    s.add_argument("--torque-noise", type=float, default=None, help="torque/force ripple [N m or N] (default 0.01; "
                   "grasp rig 0.005)")
    s.set_defaults(func=cmd_make_data)

    s = sub.add_parser("compare", help="model vs measurement: fit %%, RMSE, max error",
                       description="Inverse-dynamics torque residual, closed-loop replay through the same PID, "
                       "open-loop torque replay on short windows; per joint fit % (100 (1 - NRMSE)), RMSE, max error.")
    _common(s)
    s.add_argument("--modes", default="inverse,closed_loop,open_loop")
    s.add_argument("--window", type=float, default=0.25, help="open-loop window [s]")
    s.set_defaults(func=cmd_compare)

    s = sub.add_parser("diagnose", help="rank candidate effects by held-out error reduction",
                       description="Fit every library effect not in the model (and refit the model's own) on the "
                       "training blocks; rank by held-out delta BIC; say which effect is missing, which parameter is "
                       "off, or that none explains the residual (with its structure).")
    _common(s)
    s.add_argument("--candidates", help="comma-separated subset of effects to try")
    s.add_argument("--min-reduction", type=float, default=0.25, help="held-out reduction a candidate needs on one "
                   "joint to be accepted (default 0.25)")
    _loss_arg(s)
    s.set_defaults(func=cmd_diagnose)

    s = sub.add_parser("fit", help="add effect(s), refit, show the ladder, save the identified model",
                       description="Add effects (or --auto: diagnose-add-refit until nothing is accepted), fit "
                       "their parameters with 95 % intervals, print the held-out ladder, save a model file.")
    _common(s)
    s.add_argument("--add", help="NAME[,NAME] (NAME@joint+joint for a subset)")
    s.add_argument("--auto", action="store_true", help="run the diagnose-add-refit loop")
    s.add_argument("--rounds", type=int, default=3)
    s.add_argument("--refit-existing", action="store_true", help="refit the model's own parameters too")
    s.add_argument("--refine", action="store_true", help="then refit every parameter on the closed-loop replay "
                   "(simulation-based, slow: seconds per parameter and iteration)")
    s.add_argument("--refine-seconds", type=float, default=10.0, help="data used by --refine [s] (default 10)")
    s.add_argument("--out", metavar="MODEL.json", help="where to save the identified model")
    _loss_arg(s)
    s.set_defaults(func=cmd_fit)

    s = sub.add_parser("report", help="one self-contained HTML report",
                       description="compare + failure map + diagnose + the loop's ladder + parameter table, with "
                       "embedded PNG plots, in one HTML file.")
    _common(s)
    s.add_argument("--out", required=True, metavar="REPORT.html")
    s.add_argument("--no-loop", action="store_true", help="skip the diagnose-add-refit loop")
    s.add_argument("--rounds", type=int, default=3)
    s.add_argument("--figures", metavar="DIR", help="also write every plot as a PNG into DIR "
                   "(failure_map.png, ladder.png, overlay_<mode>.png, ...)")
    _loss_arg(s)
    s.set_defaults(func=cmd_report)
    from huminitive_env import fleet  # diagnose on many robots' logs, one job each (also `huminitive diagnose-fleet`)

    fleet.register(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError, KeyError) as exc:  # user errors: one clear line, no traceback
        msg = str(exc) if not isinstance(exc, KeyError) else f"missing entry {exc}"
        if isinstance(exc, OSError) and not isinstance(exc, FileNotFoundError) and exc.filename:
            msg = f"{exc.filename}: {exc.strerror or exc}"
        msg = " ".join(msg.split())  # one line
        print(f"huminitive-id {args.command}: error: {msg}", file=sys.stderr)
        if getattr(args, "json", False):
            print(json.dumps({"error": msg}))
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
