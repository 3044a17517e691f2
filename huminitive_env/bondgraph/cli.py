"""``huminitive grasp-table5`` and ``huminitive grasp-sweep``: the bond-graph grasp study."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

__all__ = ["register"]


def _jsonable(obj):
    """NaN/inf -> None, tuples -> lists, recursively (strict JSON)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    return obj


def _add_model_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--drive", choices=("effort", "flow"), default="effort",
                   help="finger drive Sf_i: 'effort' = force source of --grip-force (default), "
                        "'flow' = velocity source closing the finger by grip_force/Ks")
    p.add_argument("--drive-rise", type=float, default=None, metavar="S",
                   help="drive rise / closing time in s (default: 0 = step for effort, 0.1 for flow)")
    p.add_argument("--no-dry-friction", action="store_true",
                   help="interface friction Rf*v only (no mu*N^m term): the object then never stops sliding")
    p.add_argument("--grip-force", type=float, default=None, metavar="N",
                   help="squeeze force per finger in N (default: GraspParams, 1 N)")
    p.add_argument("--friction-coeff", type=float, default=None, metavar="MU",
                   help="mu of the dry interface friction mu*N^m (default: FingerParams)")
    p.add_argument("--t-end", type=float, default=None, metavar="S",
                   help="simulated time per run in s (default: 16 * slowest Rd/Ks, at least 2 s)")


def _model_and_base(args):
    from huminitive_env.bondgraph.grasp import GraspModel
    from huminitive_env.params import GraspParams

    if args.t_end is not None and not (math.isfinite(args.t_end) and args.t_end > 0):
        raise ValueError(f"--t-end must be > 0 s, got {args.t_end}")
    model = GraspModel(drive=args.drive, dry_friction=not args.no_dry_friction, drive_rise_s=args.drive_rise)
    base = GraspParams()
    if args.grip_force is not None:
        base = dataclasses.replace(base, grip_force_n=args.grip_force)
    if args.friction_coeff is not None:
        base = dataclasses.replace(
            base, fingers=tuple(dataclasses.replace(f, friction_coeff=args.friction_coeff) for f in base.fingers))
    return model, base


def _cmd_table5(args) -> int:
    from huminitive_env.bondgraph.grasp import simulate_grasp
    from huminitive_env.bondgraph.metrics import grasp_metrics
    from huminitive_env.bondgraph.table5 import FIG16_CASES, format_table5, grasp_params_for, run_table5

    model, base = _model_and_base(args)
    results = run_table5(model, base, t_end=args.t_end)
    table = format_table5(results)
    files = []
    if args.out is not None:
        from huminitive_env.atomic import write_text_atomic
        from huminitive_env.bondgraph.plots import plot_fig16

        out = Path(args.out)
        runs, settle = {}, {}
        for label, (ks, rd, rf) in FIG16_CASES.items():
            runs[label] = simulate_grasp(grasp_params_for(ks, rd, rf, base), model, t_end=args.t_end)
            settle[label] = grasp_metrics(runs[label]).axes["z"].settling_time_s
        files.append(str(plot_fig16(runs, out / "fig16_velocity.png", settle)))
        files.append(str(write_text_atomic(out / "table5.txt", table + "\n")))
        payload = {"model": model.as_dict(), "rows": results}
        files.append(str(write_text_atomic(out / "table5.json", json.dumps(_jsonable(payload), indent=2) + "\n")))
    if args.json:
        print(json.dumps(_jsonable({
            "command": "grasp-table5",
            "model": model.as_dict(),
            "units": {"peak_velocity": "um/s", "settling_time": "s", "peak_displacement": "mm",
                      "steady_displacement": "mm"},
            "rows": results,
            "files": files,
        }), indent=2))
    else:
        print(f"Table 5 vs the Fig. 6 bond-graph model ({model.drive} drive, "
              f"{'viscous + dry' if model.dry_friction else 'viscous only'} interface friction); "
              "x, y are zero by the 120-degree symmetry of the grasp\n")
        print(table)
        for f in files:
            print(f"wrote {f}")
    return 0


def _cmd_sweep(args) -> int:
    from huminitive_env.bondgraph.sweep import parse_grid, run_sweep, write_sweep_csv
    from huminitive_env.jobs import backend_from_args

    backend = backend_from_args(args)
    model, base = _model_and_base(args)
    ks = parse_grid(args.ks, "--ks")
    rd = parse_grid(args.rd, "--rd", allow_zero=True)
    rf = parse_grid(args.rf, "--rf", allow_zero=not model.dry_friction)
    n = len(ks) * len(rd) * len(rf)
    if n > args.max_runs:
        raise ValueError(f"sweep has {n} grid points, more than --max-runs {args.max_runs}")
    jobs_dir = args.jobs_dir or (Path(args.out) / "jobs" if args.out is not None else None)
    records = run_sweep(ks, rd, rf, model, base, t_end=args.t_end, backend=backend, jobs_dir=jobs_dir,
                        progress=True)
    files = []
    if args.out is not None:
        from huminitive_env.bondgraph.plots import plot_sweep_heatmaps

        out = Path(args.out)
        files.append(str(write_sweep_csv(records, out / "sweep.csv")))
        files += [str(p) for p in plot_sweep_heatmaps(records, out)]
    if args.json:
        print(json.dumps(_jsonable({
            "command": "grasp-sweep",
            "model": model.as_dict(),
            "grids": {"ks_n_per_m": ks, "rd_ns_per_m": rd, "rf_ns_per_m": rf},
            "records": records,
            "files": files,
        }), indent=2))
    else:
        print(f"{'Ks':>5} {'Rd':>5} {'Rf':>5} {'slip[um]':>10} {'drop[mm]':>9} {'steady[mm]':>10} "
              f"{'settle[s]':>9} {'|v|max[mm/s]':>12} held")
        for r in records:
            print(f"{r['ks_n_per_m']:>5g} {r['rd_ns_per_m']:>5g} {r['rf_ns_per_m']:>5g} "
                  f"{r['max_slip_m'] * 1e6:>10.3g} {r['peak_drop_m'] * 1e3:>9.4g} "
                  f"{r['steady_drop_m'] * 1e3:>10.4g} {r['settling_time_s']:>9.3g} "
                  f"{r['peak_speed_m_s'] * 1e3:>12.4g} {'yes' if r['held'] else 'NO'}")
        for f in files:
            print(f"wrote {f}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``grasp-table5`` and ``grasp-sweep`` to the ``huminitive`` command line."""
    p = sub.add_parser(
        "grasp-table5",
        help="Simulate the Fig. 6 bond graph for Table 5's seven pad parameter sets and compare with Table 5.",
        description="Three soft fingers (Kelvin-Voigt pads Ks||Rd, interface friction Rf [+ mu N^m]) hold a "
                    "100 g cylinder against gravity. For each Table 5 row prints peak velocity, settling time, "
                    "peak and steady-state displacement per axis next to the published values; --out adds "
                    "Fig. 16-style velocity plots and the table as text and JSON.")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="folder for fig16_velocity.png, table5.txt and table5.json (default: none written)")
    _add_model_options(p)
    p.set_defaults(func=_cmd_table5)

    p = sub.add_parser(
        "grasp-sweep",
        help="Sweep pad stiffness Ks and damping Rd, Rf; CSV and heat maps of slip, object drop and settling time.",
        description="Runs the Fig. 6 bond-graph grasp on the grid Ks x Rd x Rf (same values on all fingers) "
                    "and reports interface slip, peak/steady object drop, v_z settling time and whether the "
                    "object is held. Grids are 'a,b,c' or 'start:stop:count'.")
    p.add_argument("--ks", default="10,15,20", help="pad stiffness grid in N/m (default 10,15,20)")
    p.add_argument("--rd", default="5,10,15,20", help="pad damping grid in N s/m (default 5,10,15,20)")
    p.add_argument("--rf", default="5,10,15,20", help="interface friction grid in N s/m (default 5,10,15,20)")
    p.add_argument("--max-runs", type=int, default=1000, help="refuse grids with more points (default 1000)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="folder for sweep.csv and sweep_slip/drop/settling.png (default: none written)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    _add_model_options(p)
    from huminitive_env.jobs import add_backend_arguments

    add_backend_arguments(p, jobs_dir_help="keep each grid point's record here as it finishes; a rerun with the "
                          "same folder skips the points found (default: OUT/jobs with --out, else none)")
    p.set_defaults(func=_cmd_sweep)
