"""``huminitive diagnose-fleet``: ``huminitive-id diagnose`` on many robots' logs, one job per log, and a fleet
table of which effect each log is missing.

Each positional argument is one robot's log (a measurement CSV with its sidecar, or a folder of runs of
that robot, as ``huminitive-id diagnose`` takes them). Every log is diagnosed on its own by the public
command ``huminitive-id diagnose LOG --json [--diagnose-args ...]`` (the same options, the same JSON), as
one job of :mod:`huminitive_env.jobs`: serially, in ``--workers`` processes or as Ray tasks
(``--ray``, ``--ray-address``). A log that cannot be read is reported in its row (exit code 2 at the end);
the others still run.

    huminitive diagnose-fleet robots/*/run.csv --out runs/fleet --ray --workers 2
    huminitive diagnose-fleet a.csv b.csv --diagnose-args="--model robot.xml --resample 500" --json

With ``--out DIR``: ``DIR/fleet.md`` (the table), ``DIR/fleet.json`` (what ``--json`` prints) and
``DIR/jobs/`` (one result per log as it finishes; a rerun skips logs whose files and options are
unchanged). On a cluster, the logs must be readable at the same path on every node.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import shlex
from pathlib import Path

__all__ = ["register", "diagnose_log", "fleet_table"]


def _fingerprint(path: Path) -> str:
    """sha256 of the log's files, names included (CSV and sidecar, or every file of a folder): a changed log is
    a new job."""
    from huminitive_env.identify.io import sidecar_path
    from huminitive_env.jobs import file_digest

    if path.is_dir():
        return file_digest(path, names=True)
    sidecar = sidecar_path(path)
    return file_digest(path, sidecar if sidecar.is_file() else None, names=True)


def diagnose_log(job: dict) -> dict:
    """One job ``{"log", "options"}``: ``huminitive-id diagnose LOG --json OPTIONS``; its exit code and JSON."""
    from huminitive_env.identify.cli import main

    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        code = main(["diagnose", job["log"], "--json", *job["options"]])
    out = buf.getvalue()
    try:
        diagnosis = json.loads(out)
    except json.JSONDecodeError:
        diagnosis = {"error": " ".join((err.getvalue() or out or "no output").split())[-500:]}
    return {"log": job["log"], "exit_code": code, "diagnosis": diagnosis}


def _row(rec: dict) -> dict:
    """The fleet table's row of one log's result."""
    d = rec["diagnosis"]
    if rec["exit_code"] != 0 or "error" in d:
        return {"log": rec["log"], "verdict": "error", "missing_effect": None, "joints": [],
                "heldout_error_reduction": None, "delta_bic": None, "equivalent": [],
                "message": d.get("error", f"exit code {rec['exit_code']}")}
    best = d.get("best")
    cand = next((c for c in d.get("candidates", []) if c["effect"] == best and c.get("accepted")), None)
    return {"log": rec["log"], "verdict": d["verdict"], "missing_effect": best if cand else None,
            "joints": list(cand["joints"]) if cand else [],
            "heldout_error_reduction": cand["heldout_error_reduction"] if cand else None,
            "delta_bic": cand["delta_bic"] if cand else None, "equivalent": list(cand.get("equivalent") or [])
            if cand else [], "message": d["message"]}


def fleet_table(rows: list[dict]) -> str:
    """Markdown: one row per log, then how many logs miss each effect."""
    out = ["| log | verdict | missing effect | joints | held-out error removed | delta BIC | could also be |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        red = "-" if r["heldout_error_reduction"] is None else f"{100 * r['heldout_error_reduction']:.1f} %"
        bic = "-" if r["delta_bic"] is None else f"{r['delta_bic']:.0f}"
        out.append(f"| {r['log']} | {r['verdict']} | {r['missing_effect'] or '-'} | {','.join(r['joints']) or '-'} "
                   f"| {red} | {bic} | {', '.join(r['equivalent']) or '-'} |")
    counts: dict = {}
    for r in rows:
        k = r["missing_effect"] or ("error" if r["verdict"] == "error" else f"none ({r['verdict']})")
        counts[k] = counts.get(k, 0) + 1
    out += ["", "Across the fleet: " + ", ".join(f"{k}: {n} log{'s' if n > 1 else ''}"
                                                 for k, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))]
    errors = [r for r in rows if r["verdict"] == "error"]
    out += [f"error: {r['log']}: {r['message']}" for r in errors]
    return "\n".join(out)


def _cmd_fleet(args) -> int:
    from huminitive_env.atomic import write_text_atomic
    from huminitive_env.identify.cli import build_parser as id_parser
    from huminitive_env.jobs import backend_from_args, job_key, run_jobs

    backend = backend_from_args(args)
    options = shlex.split(args.diagnose_args or "")
    for bad in ("--json", "-h", "--help"):
        if bad in options:
            raise ValueError(f"--diagnose-args: {bad} is the fleet command's own")
    try:  # refuse bad options before any job runs
        with contextlib.redirect_stderr(io.StringIO()) as err:
            id_parser().parse_args(["diagnose", "LOG", *options])
    except SystemExit:
        raise ValueError(f"--diagnose-args {args.diagnose_args!r}: {' '.join(err.getvalue().split()[-12:])}") from None
    logs = [Path(p).resolve() for p in args.logs]
    for p in logs:
        if not p.exists():
            raise ValueError(f"log {p} not found")
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise ValueError(f"--out must be a folder, {args.out} is a file")
    jobs = [{"key": job_key(p.stem, hashlib.sha1(str(p).encode()).hexdigest()[:8]), "log": str(p),
             "options": options, "sha256": _fingerprint(p)} for p in logs]
    jobs_dir = args.jobs_dir or (args.out / "jobs" if args.out is not None else None)
    results = run_jobs(diagnose_log, jobs, backend=backend, out_dir=jobs_dir, desc="diagnose fleet")
    rows = [_row(r) for r in results]
    table = fleet_table(rows)
    payload = {"command": "diagnose-fleet", "diagnose_args": options, "logs": rows,
               "diagnoses": {r["log"]: r["diagnosis"] for r in results}}
    text = json.dumps(payload, indent=2, allow_nan=False)
    if args.out is not None:
        write_text_atomic(args.out / "fleet.md", table + "\n")
        write_text_atomic(args.out / "fleet.json", text + "\n")
    print(text if args.json else table + (f"\nwrote {args.out}/fleet.md, fleet.json" if args.out else ""))
    return 2 if any(r["verdict"] == "error" for r in rows) else 0


def register(sub: argparse._SubParsersAction) -> None:
    from huminitive_env.jobs import add_backend_arguments

    p = sub.add_parser("diagnose-fleet", help="huminitive-id diagnose on many robots' logs (one job each): a table "
                       "of which effect each log is missing",
                       description=__doc__.split("\n\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("logs", nargs="+", metavar="LOG", help="one robot's log each: a measurement CSV (sidecar beside "
                   "it) or a folder of that robot's runs")
    p.add_argument("--diagnose-args", default="", metavar="ARGS", help="options for every 'huminitive-id "
                   "diagnose' run, as one string after =, e.g. --diagnose-args=\"--model robot.xml --resample 500\"")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="write fleet.md, fleet.json and jobs/ here")
    p.add_argument("--json", action="store_true", help="print one JSON object (rows and every diagnosis)")
    add_backend_arguments(p, jobs_dir_help="keep each log's diagnosis here as it finishes; a rerun skips unchanged "
                          "logs (default: OUT/jobs with --out, else none)")
    p.set_defaults(func=_cmd_fleet)
