"""Compare trained policies with the PID baseline on Huminitive-PickPlace-v0.

Every policy (any number of Stable-Baselines3 zips, plus the PID baseline) runs the same
seeded episodes (episode i: seed S+i) for each object (egg, tomato). Reported with 95 %
confidence intervals: success rate, broken eggs and bruised tomatoes (Wilson score
intervals), cycle time and placement error (successful episodes), peak contact force and joint
energy (all episodes) (Student t), and for learned policies the paired cycle-time difference to
the baseline on the episodes both complete.

``--robustness`` repeats the evaluation with perturbed physics: joint friction
(``ENV_JOINT_FRICTION.scaled(f)``), the pads (Ks, Rd, Rf, mu of all three fingers times f),
and both, for each factor f of ``--factors`` (default 0.7 and 1.3).

Outputs in ``--out`` (all written atomically): ``summary.md`` (markdown tables),
``summary.csv``, ``results.json``, ``episodes.csv`` (every episode), ``bars.png`` (nominal metrics), ``robustness.png`` (with
``--robustness``) and ``trajectory.png`` (end-effector path and grip force of one episode per
object, learned vs baseline). The figures need matplotlib (the ``plot`` extra): without it they
are skipped with a note on stderr (``--plots`` makes that an error, ``--no-plots`` skips them).

``--json`` prints one JSON object keyed by policy, then object, then metric::

    {"pid_baseline": {"egg": {"success_rate": 1.0, "success_rate_ci95": [0.93, 1.0], ...},
                      "tomato": {...}},
     "ppo_residual": {...}}

With ``--robustness`` the perturbed conditions are further top-level keys
``"<policy>@<condition>"`` (e.g. ``"pid_baseline@friction_x0.7"``) of the same shape.
A metric without data (e.g. cycle time with no success) is ``null``.

With no policy arguments the shipped policies (``policies/*/model.zip``) and the PID baseline
are evaluated. Examples::

    python eval/evaluate.py                                   # shipped policies + baseline
    python eval/evaluate.py --episodes 50 --robustness --out docs/eval
    python eval/evaluate.py mine=logs/ppo/Huminitive-PickPlace-v0_1/best_model.zip --json
    python eval/evaluate.py --robustness --ray --workers 2        # the same jobs as Ray tasks (docs/parallel.md)

Every (policy, object, condition) is one job (``huminitive_env.jobs``): serial with ``--workers 1``,
local processes with ``--workers N``, Ray tasks with ``--ray`` (a local Ray) or ``--ray-address
ADDR`` (a cluster), the same numbers on every backend. Each finished job is written to
``--jobs-dir`` (default ``OUT/jobs``) at once; a rerun with the same folder evaluates only the jobs
not found there (a changed model file, VecNormalize statistics, config.yml, episode count or seed is a
new job). With processes or Ray the jobs start longest first (:func:`job_cost`: the learned policies'
before the baseline's), which keeps a long job from running alone at the end; the output order is
unchanged.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
try:
    import huminitive_env  # noqa: F401
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, str(ROOT))
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))

from huminitive_env.atomic import save_figure_atomic, write_text_atomic  # noqa: E402
from huminitive_env.jobs import add_backend_arguments, backend_from_args, file_digest, job_key, run_jobs  # noqa: E402
from huminitive_env.rl.policy import policy_files  # noqa: E402
from huminitive_env.evaluation import (  # noqa: E402
    ENV_ID,
    EpisodeResult,
    EpisodeTrace,
    mean_ci95,
    run_episode,
    summarize,
    wilson_ci95,
)

BASELINE = "pid_baseline"
OBJECTS = ("egg", "tomato")
POLICIES_DIR = ROOT / "policies"
MODEL_NAMES = ("model.zip", "best_model.zip", "last_model.zip")

METRICS = (
    # key, label, unit scale, format
    ("success_rate", "success rate", 1.0, "{:.0%}"),
    ("broken_rate", "broken eggs", 1.0, None),
    ("bruised_rate", "bruised tomatoes", 1.0, None),
    ("cycle_time_s", "cycle time [s]", 1.0, "{:.2f}"),
    ("placement_error_m", "placement error [mm]", 1e3, "{:.1f}"),
    ("peak_contact_force_n", "peak contact force [N]", 1.0, "{:.2f}"),
    ("joint_energy_j", "joint energy [J]", 1.0, "{:.2f}"),
)


# ----------------------------------------------------------------------------- conditions
def conditions(robustness: bool, factors) -> list[dict]:
    out = [{"name": "nominal", "friction": 1.0, "pads": 1.0}]
    if robustness:
        for kind in ("friction", "pads", "both"):
            for f in factors:
                out.append({"name": f"{kind}_x{f:g}", "friction": f if kind in ("friction", "both") else 1.0,
                            "pads": f if kind in ("pads", "both") else 1.0})
    return out


# ----------------------------------------------------------------------------- policies
def resolve_policy(arg: str, vecnormalize: str | None = None) -> dict:
    """``[label=]path`` (a model zip or a folder holding one) as a picklable policy spec."""
    label, sep, path = arg.partition("=")
    if not sep:
        label, path = "", arg
    p = Path(path)
    if p.is_dir():
        found = next((p / n for n in MODEL_NAMES if (p / n).is_file()), None)
        if found is None:
            raise SystemExit(f"no {' / '.join(MODEL_NAMES)} in {p}")
        p = found
    if not p.is_file():
        raise SystemExit(f"policy file {p} not found")
    if vecnormalize is not None and not Path(vecnormalize).is_file():
        raise SystemExit(f"VecNormalize file {vecnormalize} not found")
    if not label:
        label = p.parent.name if p.stem in ("model", "best_model", "last_model") else p.stem
    if label == BASELINE or "@" in label:
        raise SystemExit(f"policy label {label!r} is reserved or contains '@'")
    # the hash of every file the policy loads (model, statistics, config.yml) makes a retrained model a new job
    # for the --jobs-dir cache
    return {"label": label, "model": str(p), "vecnormalize": vecnormalize,
            "sha256": file_digest(*policy_files(p, vecnormalize))}


def shipped_policies() -> list[dict]:
    return [resolve_policy(str(d)) for d in sorted(POLICIES_DIR.glob("*/")) if (d / "model.zip").is_file()]


def make_policy(spec: dict | None):
    """(policy, env keywords it needs) in this process; None is the PID baseline."""
    if spec is None:
        from huminitive_env.baseline import PIDBaselinePolicy

        return PIDBaselinePolicy(), {}
    import torch

    torch.set_num_threads(1)
    from huminitive_env.rl.policy import load_policy

    pol = load_policy(spec["model"], spec.get("vecnormalize"), name=spec["label"])
    return pol, pol.env_kwargs


# ----------------------------------------------------------------------------- jobs (worker side)
def _env(obj: str, cond: dict, extra: dict):
    import gymnasium as gym

    from huminitive_env.rl.physics import perturbed_physics

    return gym.make(ENV_ID, object=obj, **extra, **perturbed_physics(cond["friction"], cond["pads"]))


def run_job(job: dict) -> dict:
    """One (policy, object, condition): its episodes, or with ``trace`` one traced episode."""
    policy, extra = make_policy(job["policy"])
    env = _env(job["object"], job["condition"], extra)
    if job.get("trace"):
        tr = EpisodeTrace()
        r = run_episode(env, policy, job["seed"], trace=tr)
        return {**job, "results": [asdict(r)], "trace": {k: v.tolist() for k, v in tr.as_arrays().items()}}
    res = [asdict(run_episode(env, policy, job["seed"] + i)) for i in range(job["episodes"])]
    env.close()
    return {**job, "results": res}


LEARNED_EPISODE_COST = 1.2
"""A learned policy's episode against a PID-baseline episode, in run time (the network's forward pass each
step; measured 7.7-8.2 s against 6.2-7.2 s for 2-episode jobs of bench/bench_parallel.py's grid)."""
POLICY_LOAD_COST = 1.0
"""Loading a learned policy, in PID-baseline episodes (torch, Stable-Baselines3 and the model zip; each
worker process pays the imports once, measured 3-13 s for the first job, on a quiet and a loaded machine)."""


def job_cost(job: dict) -> float:
    """A job's estimated run time in PID-baseline episodes (one is about 3 s on this machine), for
    :func:`huminitive_env.jobs.run_jobs`'s longest-first submission: the learned policies' jobs, the longer
    ones, start first, so that no long job starts last and runs alone while the other workers idle."""
    if job["policy"] is None:
        return float(job["episodes"])
    return job["episodes"] * LEARNED_EPISODE_COST + POLICY_LOAD_COST


# ----------------------------------------------------------------------------- statistics
def metrics_of(results: list[EpisodeResult]) -> dict:
    s = summarize(results)
    n = s["episodes"]
    for key in ("broken", "bruised"):
        s[f"{key}_rate"] = s[key] / n if n else math.nan
        s[f"{key}_rate_ci95"] = list(wilson_ci95(s[key], n))
    s["success_rate_ci95"] = list(s["success_rate_ci95"])
    return s


def paired_cycle_time(results: list[EpisodeResult], base: list[EpisodeResult]) -> tuple[float, float, int]:
    """Mean (and t 95 % half-width) of policy minus baseline cycle time, episodes both complete."""
    by_seed = {r.seed: r for r in base}
    d = [r.cycle_time_s - by_seed[r.seed].cycle_time_s for r in results
         if r.success and r.seed in by_seed and by_seed[r.seed].success]
    m, h = mean_ci95(d)
    return m, h, len(d)


def _clean(x):
    """JSON-safe: NaN -> None, numpy scalars -> Python."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    return x


# ----------------------------------------------------------------------------- formatting
def _fmt_rate(m: dict, key: str, count_key: str | None = None) -> str:
    lo, hi = m[f"{key}_ci95"]
    if count_key:
        return f"{m[count_key]}/{m['episodes']} [{lo:.0%}, {hi:.0%}]"
    return f"{m[key]:.0%} [{lo:.0%}, {hi:.0%}]"


def _fmt_mean(m: dict, key: str, scale: float, fmt: str) -> str:
    v, h = m.get(key), m.get(f"{key}_ci95")
    if v is None or not math.isfinite(v):
        return "-"
    return f"{fmt.format(v * scale)} +- {fmt.replace('+', '').format(h * scale)}"


def markdown(table: dict, conds: list[dict], args) -> str:
    cols = ["policy", "object", "success rate [95 % CI]", "broken eggs", "bruised tomatoes", "cycle time [s]",
            "placement error [mm]", "peak contact force [N]", "joint energy [J]"]
    out = [f"Huminitive-PickPlace-v0, {args.episodes} episodes per object and policy (seeds {args.seed}.."
           f"{args.seed + args.episodes - 1}, the same for every policy); +- is the 95 % CI half-width (Student t), "
           "[..] the 95 % Wilson interval; cycle time and placement error over successful episodes.", ""]
    for c in conds:
        title = "Nominal physics" if c["name"] == "nominal" else (
            f"Perturbed physics `{c['name']}` (joint friction x{c['friction']:g}, pads x{c['pads']:g})")
        out += [f"### {title}", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        for label, per_obj in table[c["name"]].items():
            for obj, m in per_obj.items():
                cells = [label, obj, _fmt_rate(m, "success_rate"), _fmt_rate(m, "broken_rate", "broken"),
                         _fmt_rate(m, "bruised_rate", "bruised"),
                         _fmt_mean(m, "cycle_time_s", 1.0, "{:.2f}"),
                         _fmt_mean(m, "placement_error_m", 1e3, "{:.1f}"),
                         _fmt_mean(m, "peak_contact_force_n", 1.0, "{:.2f}"),
                         _fmt_mean(m, "joint_energy_j", 1.0, "{:.2f}")]
                out.append("| " + " | ".join(cells) + " |")
        paired = [(label, obj, m) for label, per_obj in table[c["name"]].items() for obj, m in per_obj.items()
                  if "cycle_time_vs_baseline_s" in m]
        if paired:
            out += ["", "Paired cycle-time difference to the PID baseline (same seeds, episodes both complete):", "",
                    "| policy | object | episodes | cycle time - baseline [s] |", "|---|---|---|---|"]
            for label, obj, m in paired:
                out.append(f"| {label} | {obj} | {m['cycle_time_vs_baseline_episodes']} | "
                           f"{_fmt_mean(m, 'cycle_time_vs_baseline_s', 1.0, '{:+.2f}')} |")
        out.append("")
    return "\n".join(out)


def csv_text(table: dict, conds: list[dict]) -> str:
    keys = ["episodes", "success_rate", "success_rate_ci95_low", "success_rate_ci95_high", "broken", "broken_rate",
            "broken_rate_ci95_low", "broken_rate_ci95_high", "bruised", "bruised_rate", "bruised_rate_ci95_low",
            "bruised_rate_ci95_high", "cycle_time_s", "cycle_time_s_ci95", "placement_error_m",
            "placement_error_m_ci95", "peak_contact_force_n", "peak_contact_force_n_ci95", "joint_energy_j",
            "joint_energy_j_ci95", "cycle_time_vs_baseline_s", "cycle_time_vs_baseline_s_ci95"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["condition", "joint_friction_scale", "pad_scale", "policy", "object"] + keys)
    for c in conds:
        for label, per_obj in table[c["name"]].items():
            for obj, m in per_obj.items():
                row = []
                for k in keys:
                    base, _, side = k.rpartition("_ci95_")
                    if side in ("low", "high"):
                        v = m[f"{base}_ci95"][0 if side == "low" else 1]
                    else:
                        v = m.get(k, "")
                    row.append("" if v is None or (isinstance(v, float) and not math.isfinite(v)) else v)
                w.writerow([c["name"], c["friction"], c["pads"], label, obj] + row)
    return buf.getvalue()


def episodes_csv(results: dict, conds: list[dict]) -> str:
    """Every episode: condition, policy, then the EpisodeResult fields."""
    fields = list(EpisodeResult.__dataclass_fields__)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["condition", "policy"] + fields)
    order = {c["name"]: i for i, c in enumerate(conds)}
    for (cname, label, _), res in sorted(results.items(), key=lambda kv: order[kv[0][0]]):
        for r in res:
            w.writerow([cname, label] + [getattr(r, f) for f in fields])
    return buf.getvalue()


# ----------------------------------------------------------------------------- plots
def matplotlib_missing() -> str | None:
    """Why matplotlib cannot be imported (None if it can): the figures are optional."""
    try:
        import matplotlib  # noqa: F401
    except ImportError as exc:
        return str(exc)
    return None


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _err(m: dict, key: str, scale: float) -> tuple[float, float, float]:
    v = m.get(key)
    if v is None or not math.isfinite(v):
        return math.nan, 0.0, 0.0
    ci = m.get(f"{key}_ci95")
    if isinstance(ci, list):  # Wilson interval of a rate
        return v * scale, max(0.0, v - ci[0]) * scale, max(0.0, ci[1] - v) * scale
    return v * scale, ci * scale, ci * scale


def plot_bars(per_policy: dict, path: Path, title: str) -> Path:
    plt = _plt()
    labels = list(per_policy)
    fig, axes = plt.subplots(1, len(METRICS), figsize=(2.6 * len(METRICS), 3.6))
    width = 0.8 / max(1, len(labels))
    for ax, (key, name, scale, _) in zip(axes, METRICS):
        for i, label in enumerate(labels):
            xs, ys, lo, hi = [], [], [], []
            for j, obj in enumerate(OBJECTS):
                if obj not in per_policy[label]:
                    continue
                v, a, b = _err(per_policy[label][obj], key, scale)
                xs.append(j + (i - (len(labels) - 1) / 2) * width)
                ys.append(v)
                lo.append(a)
                hi.append(b)
            ax.bar(xs, ys, width, yerr=[lo, hi], capsize=3, label=label)
        ax.set_xticks(range(len(OBJECTS)), OBJECTS)
        ax.set_title(name, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_figure_atomic(fig, path, dpi=110)


def plot_robustness(table: dict, conds: list[dict], path: Path) -> Path:
    plt = _plt()
    labels = list(table["nominal"])
    names = [c["name"] for c in conds]
    panels = (("success_rate", "success rate", 1.0), ("cycle_time_s", "cycle time [s]", 1.0),
              ("placement_error_m", "placement error [mm]", 1e3))
    objs = [o for o in OBJECTS if o in next(iter(table["nominal"].values()))]
    fig, axes = plt.subplots(len(objs), len(panels), figsize=(5.0 * len(panels), 3.4 * len(objs)), squeeze=False)
    width = 0.8 / max(1, len(labels))
    for r, obj in enumerate(objs):
        for c, (key, name, scale) in enumerate(panels):
            ax = axes[r, c]
            for i, label in enumerate(labels):
                vals = [_err(table[n][label][obj], key, scale) for n in names]
                xs = [k + (i - (len(labels) - 1) / 2) * width for k in range(len(names))]
                ax.bar(xs, [v[0] for v in vals], width, yerr=[[v[1] for v in vals], [v[2] for v in vals]],
                       capsize=2, label=label)
            ax.set_xticks(range(len(names)), names, rotation=30, ha="right", fontsize=7)
            ax.set_title(f"{obj}: {name}", fontsize=9)
            ax.grid(axis="y", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Perturbed physics: joint friction / pad parameters scaled", fontsize=10)
    fig.tight_layout()
    return save_figure_atomic(fig, path, dpi=110)


def plot_trajectories(traces: dict, path: Path, seed: int) -> Path:
    """traces[object][policy] = trace dict (t_s, tool_pos_m, pad_force_n)."""
    plt = _plt()
    objs = [o for o in OBJECTS if o in traces]
    fig, axes = plt.subplots(len(objs), 3, figsize=(14, 3.8 * len(objs)), squeeze=False)
    for r, obj in enumerate(objs):
        for label, tr in traces[obj].items():
            t = np.asarray(tr["t_s"])
            p = np.asarray(tr["tool_pos_m"])
            f = np.asarray(tr["pad_force_n"])
            style = {"ls": "--", "color": "k"} if label == BASELINE else {}
            axes[r, 0].plot(p[:, 1], p[:, 0], lw=1.2, label=label, **style)
            axes[r, 1].plot(p[:, 1], p[:, 2], lw=1.2, label=label, **style)
            axes[r, 2].plot(t, f.mean(axis=1), lw=1.2, label=label, **style)
        axes[r, 0].set(title=f"{obj}: end-effector path, top view", xlabel="y [m]", ylabel="x [m]")
        axes[r, 1].set(title=f"{obj}: end-effector path, side view", xlabel="y [m]", ylabel="z [m]")
        axes[r, 2].set(title=f"{obj}: grip force (mean pad normal force)", xlabel="t [s]", ylabel="N")
        for a in axes[r, :2]:
            a.set_aspect("equal", adjustable="datalim")
        for a in axes[r]:
            a.grid(alpha=0.3)
            a.legend(fontsize=7)
    fig.suptitle(f"One episode per object (seed {seed}), learned vs PID baseline", fontsize=10)
    fig.tight_layout()
    return save_figure_atomic(fig, path, dpi=110)


# ----------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] + " " + __doc__.split("\n\n")[1],
                                epilog="JSON: {policy: {object: {metric: value}}}; robustness conditions as "
                                       "'<policy>@<condition>' keys.",
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("policies", nargs="*", metavar="[LABEL=]MODEL",
                   help="SB3 model zip (or a folder with model.zip / best_model.zip); VecNormalize statistics and "
                        "config.yml are found beside it. Default: policies/*/model.zip")
    p.add_argument("--vecnormalize", action="append", default=None, metavar="PKL",
                   help="VecNormalize statistics for the policies, in order (default: found beside each model)")
    p.add_argument("--no-baseline", action="store_true", help="leave out the PID baseline")
    p.add_argument("--objects", nargs="+", choices=OBJECTS, default=list(OBJECTS))
    p.add_argument("--episodes", type=int, default=50, help="episodes per object, policy and condition (default 50)")
    p.add_argument("--seed", type=int, default=1000, help="seed of the first episode (default 1000)")
    p.add_argument("--robustness", action="store_true", help="also evaluate under perturbed physics")
    p.add_argument("--factors", type=float, nargs="+", default=[0.7, 1.3], help="perturbation factors (default 0.7 1.3)")
    p.add_argument("--out", type=Path, default=Path("runs/eval"), help="output folder (default runs/eval)")
    plots = p.add_mutually_exclusive_group()
    plots.add_argument("--plots", action="store_true",
                       help="require the figures (fails early without matplotlib; default: made if it is installed)")
    plots.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                   help="worker processes, or the CPUs of the local Ray with --ray (default 2)")
    p.add_argument("--json", action="store_true", help="print the JSON object (and nothing else) on stdout")
    add_backend_arguments(p, workers=False, jobs_dir_help="write each finished job here at once (atomically); a "
                          "rerun with the same folder evaluates only the missing jobs (default OUT/jobs)")
    return p


def main(argv: list[str] | None = None) -> dict:
    args = build_parser().parse_args(argv)
    if args.episodes < 1:
        raise SystemExit("--episodes must be >= 1")
    backend = backend_from_args(args)
    if any(not (math.isfinite(f) and f > 0) for f in args.factors):
        raise SystemExit("--factors must be > 0")
    log = (lambda *a: print(*a, file=sys.stderr, flush=True)) if args.json else (lambda *a: print(*a, flush=True))
    vns = args.vecnormalize or []
    if vns and len(vns) != len(args.policies):
        raise SystemExit(f"--vecnormalize given {len(vns)} times for {len(args.policies)} policies")
    specs = ([resolve_policy(a, vns[i] if vns else None) for i, a in enumerate(args.policies)]
             if args.policies else shipped_policies())
    labels = [s["label"] for s in specs]
    if len(set(labels)) != len(labels):
        raise SystemExit(f"duplicate policy labels {labels}; name them with LABEL=PATH")
    entries = ([(BASELINE, None)] if not args.no_baseline else []) + [(s["label"], s) for s in specs]
    if not entries:
        raise SystemExit("nothing to evaluate (no policies and --no-baseline)")
    conds = conditions(args.robustness, args.factors)
    make_plots = not args.no_plots
    if make_plots:
        missing = matplotlib_missing()
        if missing and args.plots:
            raise SystemExit(f"--plots needs matplotlib ({missing}): pip install 'huminitive-env[plot]'")
        if missing:
            print(f"no figures: matplotlib is not installed ({missing}); pip install 'huminitive-env[plot]' for them, "
                  "--no-plots silences this note", file=sys.stderr, flush=True)
            make_plots = False

    jobs = [{"key": job_key(c["name"], label, obj), "label": label, "policy": spec, "object": obj, "condition": c,
             "seed": args.seed, "episodes": args.episodes}
            for c in conds for label, spec in entries for obj in args.objects]
    if make_plots:
        jobs += [{"key": job_key("trace", label, obj), "label": label, "policy": spec, "object": obj,
                  "condition": conds[0], "seed": args.seed, "episodes": 1, "trace": True}
                 for label, spec in entries for obj in args.objects]
    n_eps = sum(j["episodes"] for j in jobs if not j.get("trace"))
    log(f"evaluating {len(entries)} policies x {len(args.objects)} objects x {len(conds)} conditions "
        f"x {args.episodes} episodes = {n_eps} episodes on {backend.describe()}")
    t0 = time.time()
    done = run_jobs(run_job, jobs, backend=backend, out_dir=args.jobs_dir or args.out / "jobs", desc="evaluate",
                    log=log, cost=job_cost)
    log(f"done in {time.time() - t0:.1f} s")

    results = {(d["condition"]["name"], d["label"], d["object"]): [EpisodeResult(**r) for r in d["results"]]
               for d in done if not d.get("trace")}
    table: dict = {c["name"]: {} for c in conds}
    for (cname, label, obj), res in results.items():
        m = metrics_of(res)
        if label != BASELINE and (cname, BASELINE, obj) in results:
            d, h, k = paired_cycle_time(res, results[(cname, BASELINE, obj)])
            m.update(cycle_time_vs_baseline_s=d, cycle_time_vs_baseline_s_ci95=h, cycle_time_vs_baseline_episodes=k)
        table[cname].setdefault(label, {})[obj] = m
    for cname in table:  # stable order: entries, then objects
        table[cname] = {label: {o: table[cname][label][o] for o in args.objects}
                        for label, _ in entries if label in table[cname]}

    out_json = {}
    for c in conds:
        for label, per_obj in table[c["name"]].items():
            out_json[label if c["name"] == "nominal" else f"{label}@{c['name']}"] = per_obj
    out_json = _clean(out_json)

    out = args.out
    md = markdown(table, conds, args)
    write_text_atomic(out / "summary.md", md + "\n")
    write_text_atomic(out / "summary.csv", csv_text(table, conds))
    write_text_atomic(out / "results.json", json.dumps(out_json, indent=2) + "\n")
    write_text_atomic(out / "episodes.csv", episodes_csv(results, conds))
    if make_plots:
        plot_bars(table["nominal"], out / "bars.png",
                  f"Nominal physics, {args.episodes} episodes per object (95 % CI)")
        if args.robustness:
            plot_robustness(table, conds, out / "robustness.png")
        traces: dict = {}
        for d in done:
            if d.get("trace"):
                traces.setdefault(d["object"], {})[d["label"]] = d["trace"]
        plot_trajectories(traces, out / "trajectory.png", args.seed)
    if args.json:
        print(json.dumps(out_json))
    else:
        print(md)
        print(f"wrote {out}/summary.md, summary.csv, results.json, episodes.csv" + ("" if not make_plots else
              ", bars.png, trajectory.png" + (", robustness.png" if args.robustness else "")))
    return out_json


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    main()
