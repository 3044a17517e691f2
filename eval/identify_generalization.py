"""Generalization benchmark of ``huminitive_env.identify.diagnose`` on independently generated data.

The data come from ``eval/generalization/independent_sim.py``, a second data path that shares no
stepping, effect, controller or noise code with the toolkit (see its docstring), on five robots
(``eval/generalization/robots/``: the built-in arm, a 1-DOF pendulum, a planar double pendulum, a
3-DOF yaw-pitch-pitch arm and a UR5e from UR's published DH / mass data). For every robot x case x
seed a measurement (CSV + sidecar, format version 1) is written, then only the toolkit's public API
runs on it::

    meas = Measurement.load(csv); model = Model(mjcf, joints=...); d = diagnose(meas, model)

Scores:

* in-library single effect: top-1 hit when ``d.verdict == "missing_effect"`` and ``d.best.effect``
  is the hidden effect;
* pair of effects: "first of two" hit when ``d.best.effect`` is one of the two;
* clean data: false positive when ``d.verdict != "none"``;
* outside the library (cogging torque, drifting Coulomb friction, asymmetric friction; a constant
  torque bias when the library has no ``torque_bias``): hit when the verdict is ``"none"`` or
  ``"parameters_drift"``; separately, "structure named" when the structure text / message names the
  right structure (periodic in the right joint's angle; drift / time; asymmetry / direction).

Repeat runs (``--repeat R``, R >= 2; issue #11: "runs of one robot agree: the same effects are accepted on most
runs"): for every robot x case x seed, runs 0..R-1 of the same robot, hidden effect and logging conditions
(``independent_sim.draw_case(..., run=k)``: only the excitation's realisation and the noise samples are redrawn;
run 0 is the single-run case) are each diagnosed alone, and the usable ones also joined with
``Measurement.concat`` (diagnose then holds whole runs out). Per group: the effect each run names (the effect
added, ``none``, or ``effect [verdict]``), the modal one and how many runs named it (agreement), whether the
modal one is right (scored like one run), and the joined diagnosis. Summaries per robot: mean agreement, the
fraction of groups where all runs agree, and the joined top-1 against the single runs' on the same groups. Runs
the generator marks unusable are left out of the agreement (listed); a group needs two usable runs. The ordinary
report and ``summary`` are then those of run 0; the repeat results are under the JSON key ``repeat``.

Seeds 0..99 are the ones any tuning of the generator used; reports use ``--seed0 1000`` onwards
(never tuned on). Same seed -> same files, bit for bit.

    python eval/identify_generalization.py --quick                 # CI subset (3 robots x 9 cases, 8 s logs)
    python eval/identify_generalization.py --duration 20 --json > gen.json
    python eval/identify_generalization.py --robots ur5e --cases coulomb,lag --seeds 3 --keep-data --out /tmp/g
    python eval/identify_generalization.py --quick --repeat 2                # CI subset of repeat runs
    python eval/identify_generalization.py --seed0 4000 --repeat 3 --workers 2 --cases coulomb,viscous,clean

By default the toolkit is imported from this checkout (the repo root goes first on ``sys.path``);
``--toolkit-root DIR`` takes it from another tree (e.g. an exported commit).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE / "generalization"))


def _setup_toolkit(root: str | None) -> None:
    root = str(Path(root).resolve()) if root else str(REPO)
    if root in sys.path:
        sys.path.remove(root)
    sys.path.insert(0, root)
    os.environ["HUMINITIVE_GEN_TOOLKIT_ROOT"] = root   # (child processes)


if os.environ.get("HUMINITIVE_GEN_TOOLKIT_ROOT"):
    _setup_toolkit(os.environ["HUMINITIVE_GEN_TOOLKIT_ROOT"])

import numpy as np  # noqa: E402

import independent_sim as S  # noqa: E402

TUNING_SEEDS = (0, 99)
QUICK_ROBOTS = ("huminitive_arm", "double_pendulum", "ur5e")
QUICK_CASES = ("clean", "coulomb", "viscous", "payload", "lag", "sensor_offset", "cogging", "friction_drift",
               "coulomb+lag")
QUICK_REPEAT_ROBOTS = ("double_pendulum",)
QUICK_REPEAT_CASES = ("clean", "coulomb", "viscous", "lag")
STRUCTURE_WORDS = {
    # (words the toolkit uses in every failure map, e.g. "falls at", "time 16.5..19.7 s", do not count)
    "friction_drift": ("drift", "warm-up", "warm up", "decreas"),
    "asymmetric_friction": ("asymmetr", "direction-dependent", "direction dependent", "differs between directions"),
    "torque_bias": ("constant torque", "torque bias", "torque offset"),
}


# ----------------------------------------------------------------------------- classes of cases
def library_names() -> set[str]:
    from huminitive_env.identify.effects import EFFECTS  # the registry only (scoring time)

    return set(EFFECTS)


def case_class(case: str, lib: set[str]) -> str | None:
    """'library' | 'pair' | 'clean' | 'outside', or None when the case does not apply (torque_gain without
    a library counterpart)."""
    if case == "clean":
        return "clean"
    if "+" in case:
        return "pair"
    if case in S.OUTSIDE_CASES:
        return "outside"
    if case in ("torque_bias", "torque_gain"):
        if case in lib:
            return "library"
        return "outside" if case == "torque_bias" else None
    return "library"


def default_cases(lib: set[str]) -> list[str]:
    return [c for c in S.ALL_CASES if case_class(c, lib) is not None]


# ----------------------------------------------------------------------------- one run
def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, (bool, np.bool_)):
        return bool(o)
    if isinstance(o, (int, np.integer)):
        return int(o)
    if isinstance(o, (float, np.floating)):
        v = float(o)
        return v if math.isfinite(v) else None
    if o is None or isinstance(o, str):
        return o
    return str(o)


def _structure_hit(case: str, text: str, hidden: list) -> tuple[bool, dict]:
    """Does the text name the hidden structure? (and, for cogging, the detail: periods per turn found)"""
    import re

    t = text.lower()
    if case == "cogging":
        h = next(x for x in hidden if x["effect"] == "cogging")
        found = {}
        for j in h["joints"]:
            m = re.search(rf"periodic in q_{re.escape(j.lower())}, (\d+) periods per turn", t)
            if m:
                found[j] = {"periods_per_turn_found": int(m.group(1)),
                            "periods_per_turn_true": h["params"]["periods_per_turn"][j]}
        named = bool(found) or (("periodic" in t or "harmonic" in t) and any(f"q_{j}".lower() in t for j in h["joints"]))
        return named, found
    return any(w in t for w in STRUCTURE_WORDS.get(case, ())), {}


def score(rec: dict) -> dict:
    """Hit / false positive / structure named, from the recorded diagnosis (also used by --rescore)."""
    if "error" in rec or not rec.get("usable", True):
        return rec
    cls, case, verdict = rec["class"], rec["case"], rec["verdict"]
    for k in ("hit", "false_positive", "structure_named", "structure_detail", "hit_within_equivalent"):
        rec.pop(k, None)
    eq = set(rec.get("best_equivalent") or [])
    if cls == "library":
        rec["hit"] = verdict == "missing_effect" and rec["best"] == case
        # the data could not tell the hidden effect from the one named (diagnose says so): reported apart
        rec["hit_within_equivalent"] = verdict == "missing_effect" and (rec["best"] == case or case in eq)
    elif cls == "pair":
        rec["hit"] = rec["best"] in rec["parts"]
        rec["hit_within_equivalent"] = rec["hit"] or bool(eq & set(rec["parts"]))
    elif cls == "clean":
        rec["false_positive"] = verdict != "none"
        rec["hit"] = not rec["false_positive"]
    else:
        rec["hit"] = verdict == "none" or "drift" in verdict
        if case == "asymmetric_friction":
            # direction-dependent friction is Coulomb friction plus a constant while sliding: a friction effect named
            # *with* the asymmetry counts (diagnose's message names F+ and F-); a plain "coulomb" does not
            rec["hit"] = rec["hit"] or (rec["best"] in ("coulomb", "stribeck", "load_friction", "viscous")
                                        and "asymmetric" in (rec.get("message") or "").lower())
        text = " ".join(rec.get("structure_text") or []) + " " + (rec.get("message") or "")
        dr = rec.get("drift")
        if isinstance(dr, dict) and dr.get("drifting"):
            text += " drift " + " ".join(dr.get("text") or [])
        rec["structure_named"], rec["structure_detail"] = _structure_hit(case, text, rec["hidden"])
    return rec


def _diagnosis_fields(d) -> dict:
    """The fields of a record that come from one diagnosis (see :func:`score`)."""
    dd = d.as_dict()
    best = d.best
    return dict(verdict=d.verdict, best=best.effect if best else None, best_joints=list(best.joints) if best else [],
                best_params=best.params if best else None, best_equivalent=list(best.equivalent) if best else [],
                top3=[{"effect": x["effect"], "accepted": x["accepted"], "delta_bic": x.get("delta_bic"),
                       "heldout_error_reduction": x.get("heldout_error_reduction")} for x in dd["candidates"][:3]],
                cross_validated=[x["effect"] for x in dd["candidates"] if x.get("cross_validated")],
                structure_text=list(d.structure_text), message=d.message,
                drift=dd.get("drift"), skipped=sorted((dd.get("skipped") or {}).keys()) if isinstance(
                    dd.get("skipped"), dict) else dd.get("skipped"))


def run_one(robot: str, case: str, seed: int, out_dir: str, duration: float, lib: list[str], run: int = 0) -> dict:
    from huminitive_env.identify import Measurement, Model, diagnose

    lib = set(lib)
    rec: dict = {"robot": robot, "case": case, "seed": seed, "class": case_class(case, lib),
                 "parts": case.split("+") if case != "clean" else []}
    t0 = time.perf_counter()
    try:
        out = S.generate(robot, case, seed, out_dir, duration_s=duration, run=run)
    except Exception as exc:  # a generator failure is the benchmark's bug: report it loudly
        rec.update(stage="generate", error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
        return rec
    rec["seconds_generate"] = time.perf_counter() - t0
    ans = out["answer"]
    c = ans["conditions"]
    rec["csv"] = str(out["csv"])
    rec["conditions"] = {k: c.get(k) for k in ("sample_rate_hz", "physics_dt_s", "counts_per_turn",
                                                 "torque_noise_frac_of_rms", "controller", "bandwidth_hz",
                                                 "torque_source", "friction_mode", "attempts", "usable",
                                                 "rejected_runs")}
    rec["conditions"]["excitation"] = c["excitation"]["kind"]
    rec["usable"] = bool(c.get("usable", True))
    rec["hidden"] = ans["hidden"]
    r = S.ROBOTS[robot]
    t1 = time.perf_counter()
    try:
        meas = Measurement.load(out["csv"])
        model = Model(r.model_mjcf, joints=list(r.joints))
        try:
            meas.check_joints(model.ctx.joints, model.ctx.ranges, model.ctx.name)
        except Exception as exc:  # the generator let a joint run past the robot's range (limits are off in it)
            rec["usable"] = False
            rec["conditions"]["rejected_runs"] = list(rec["conditions"].get("rejected_runs") or []) + [str(exc)]
            return score(rec)
        d = diagnose(meas, model)
    except Exception as exc:
        tb = traceback.format_exc()
        rec.update(stage="diagnose", error=f"{type(exc).__name__}: {exc}", traceback=tb,
                   seconds_diagnose=time.perf_counter() - t1)
        return rec
    rec["seconds_diagnose"] = time.perf_counter() - t1
    rec.update(_diagnosis_fields(d))
    return score(rec)


def run_group(robot: str, case: str, seed: int, out_dir: str, duration: float, lib: list[str], repeat: int) -> dict:
    """Runs 0..repeat-1 of one robot x case x seed, each diagnosed alone (:func:`run_one`), and the usable ones
    joined with ``Measurement.concat`` and diagnosed once more (``joined``; None with fewer than two usable runs)."""
    from huminitive_env.identify import Measurement, Model, diagnose

    runs = []
    for k in range(repeat):
        rec = run_one(robot, case, seed, out_dir, duration, lib, run=k)
        rec["run"] = k
        runs.append(rec)
    use = [r for r in runs if _usable(r)]
    ident = {"robot": robot, "case": case, "seed": seed, "class": runs[0]["class"], "parts": runs[0]["parts"]}
    group = {**ident, "repeat": repeat, "runs": runs, "joined": None}
    if len(use) < 2:
        return group
    j: dict = {**ident, "runs_joined": [r["run"] for r in use], "hidden": use[0]["hidden"], "usable": True,
               "conditions": {"rejected_runs": []}}
    r = S.ROBOTS[robot]
    t1 = time.perf_counter()
    try:
        meas = Measurement.concat([Measurement.load(x["csv"]) for x in use])
        d = diagnose(meas, Model(r.model_mjcf, joints=list(r.joints)))
    except Exception as exc:
        j.update(stage="diagnose_joined", error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc(),
                 seconds_diagnose=time.perf_counter() - t1)
        group["joined"] = j
        return group
    j["seconds_diagnose"] = time.perf_counter() - t1
    j.update(_diagnosis_fields(d))
    info = d.runs or {"names": [], "heldout": []}
    j["heldout_runs"] = [use[info["names"].index(nm)]["run"] for nm in info["heldout"]]
    group["joined"] = score(j)
    return group


def _usable(rec: dict | None) -> bool:
    return rec is not None and "error" not in rec and rec.get("usable", True)


def _rejected(rec: dict) -> str:
    return "; ".join(str(x) for x in (rec.get("conditions") or {}).get("rejected_runs") or [])


def named_effect(rec: dict) -> str | None:
    """What one diagnosis names: the effect added (verdict missing_effect), "none", or "<best> [<verdict>]";
    None for an unusable run or an error."""
    if not _usable(rec):
        return None
    v = rec["verdict"]
    if v == "missing_effect":
        return rec["best"]
    return "none" if v == "none" else f"{rec['best']} [{v}]"


def _run_label(rec: dict) -> str:
    return named_effect(rec) or ("(error)" if "error" in rec else "(unusable)")


def repeat_stats(group: dict) -> dict:
    """Agreement of a group's runs: the effect each names, the modal one (ties: the earliest run's), how many usable
    runs named it, whether it is right (scored as for one run), and the joined diagnosis's. Needs two usable runs."""
    from collections import Counter

    runs = group["runs"]
    named = [named_effect(r) for r in runs]
    ok = [(r, n) for r, n in zip(runs, named) if n is not None]
    excluded = [{"run": r["run"], "why": r.get("error") or _rejected(r)} for r, n in zip(runs, named) if n is None]
    j = group.get("joined")
    st = {"named": named, "usable_runs": [r["run"] for r, _ in ok], "excluded": excluded, "modal": None,
          "agreement": None, "all_agree": None, "modal_hit": None,
          "joined_named": named_effect(j) if j else None, "joined_hit": bool(j.get("hit")) if _usable(j) else None}
    if len(ok) < 2:
        return st
    counts = Counter(n for _, n in ok)
    top = max(counts.values())
    modal = next(n for _, n in ok if counts[n] == top)
    st.update(modal=modal, agreement={"k": top, "n": len(ok), "rate": top / len(ok)}, all_agree=top == len(ok),
              modal_hit=bool(next(r for r, n in ok if n == modal).get("hit")))
    return st


# ----------------------------------------------------------------------------- summaries
def _frac(recs, key):
    n = len(recs)
    k = sum(1 for r in recs if r.get(key))
    return {"k": k, "n": n, "rate": (k / n) if n else None}


def summarize(runs: list[dict]) -> dict:
    ok = [r for r in runs if "error" not in r and r.get("usable", True)]
    robots = sorted({r["robot"] for r in runs}, key=list(S.ROBOTS).index)
    s: dict = {"runs": len(runs), "scored": len(ok),
               "errors": [{k: r.get(k) for k in ("robot", "case", "seed", "stage", "error")} for r in runs if "error" in r],
               "unusable_data": [{k: r.get(k) for k in ("robot", "case", "seed")} | {"why": r["conditions"]["rejected_runs"]}
                                 for r in runs if "error" not in r and not r.get("usable", True)],
               "per_robot": {}, "overall": {}}
    for rob in robots + [None]:
        rr = [r for r in ok if rob is None or r["robot"] == rob]
        lib = [r for r in rr if r["class"] == "library"]
        pair = [r for r in rr if r["class"] == "pair"]
        clean = [r for r in rr if r["class"] == "clean"]
        outs = [r for r in rr if r["class"] == "outside"]
        row = {"top1_in_library": _frac(lib, "hit"), "top1_within_equivalent": _frac(lib, "hit_within_equivalent"),
               "first_of_two": _frac(pair, "hit"),
               "false_positives": _frac(clean, "false_positive"), "outside_none": _frac(outs, "hit"),
               "outside_structure_named": _frac(outs, "structure_named")}
        if rob is None:
            s["overall"] = row
        else:
            s["per_robot"][rob] = row
    table: dict = {}
    for r in ok:
        table.setdefault(r["case"], {}).setdefault(r["robot"], []).append(r)
    s["table"] = {case: {rob: {"hits": sum(1 for x in v if x.get("hit")), "n": len(v),
                               "structure_named": sum(1 for x in v if x.get("structure_named")),
                               "best": [x.get("best") for x in v], "verdicts": [x.get("verdict") for x in v]}
                         for rob, v in per.items()} for case, per in table.items()}
    s["seconds_diagnose_mean"] = float(np.mean([r["seconds_diagnose"] for r in ok])) if ok else None
    return s


def summarize_repeat(groups: list[dict]) -> dict:
    """Per robot and overall: mean agreement over the groups with two usable runs, the fraction where all runs agree,
    where the modal effect is right, and -- on the groups with a joined diagnosis -- the joined diagnosis's scores
    against the single runs' (every usable run, and run 0 alone) in :func:`summarize`'s row format."""
    robots = sorted({g["robot"] for g in groups}, key=list(S.ROBOTS).index)
    s: dict = {"groups": len(groups), "per_robot": {}, "overall": {},
               "excluded_runs": [{"robot": g["robot"], "case": g["case"], "seed": g["seed"]} | e
                                 for g in groups for e in g["stats"]["excluded"]],
               "groups_not_scored": [{k: g[k] for k in ("robot", "case", "seed")} for g in groups
                                     if g["stats"]["agreement"] is None],
               "joined_errors": [{k: g[k] for k in ("robot", "case", "seed")} | {"error": g["joined"]["error"]}
                                 for g in groups if g.get("joined") and "error" in g["joined"]]}
    for rob in robots + [None]:
        gg = [g for g in groups if rob is None or g["robot"] == rob]
        sc = [g for g in gg if g["stats"]["agreement"] is not None]
        jg = [g for g in sc if _usable(g.get("joined"))]
        row = {"groups": len(gg), "groups_scored": len(sc),
               "mean_agreement": float(np.mean([g["stats"]["agreement"]["rate"] for g in sc])) if sc else None,
               "all_agree": _frac([g["stats"] for g in sc], "all_agree"),
               "modal_right": _frac([g["stats"] for g in sc], "modal_hit"),
               "groups_joined": len(jg),
               "joined": summarize([g["joined"] for g in jg])["overall"],
               "single_runs": summarize([r for g in jg for r in g["runs"] if _usable(r)])["overall"],
               "single_run0": summarize([g["runs"][0] for g in jg if _usable(g["runs"][0])])["overall"]}
        if rob is None:
            s["overall"] = row
        else:
            s["per_robot"][rob] = row
    return s


def _fmt(f):
    return f"{f['k']}/{f['n']}" if f["n"] else "-"


def print_repeat_report(groups: list[dict], rs: dict, repeat: int) -> None:
    p = print
    p("")
    p(f"## repeat runs: {repeat} runs per robot x case x seed (same robot, hidden effect, conditions and controller; "
      "the excitation's realisation and the noise redrawn)")
    p("named = d.best.effect when the verdict is missing_effect, 'none', or 'effect [verdict]'; agreement = runs "
      "naming the modal one / usable runs; joined = the usable runs joined with Measurement.concat (held out whole: "
      "the runs in brackets); the table above is run 0 of each group")
    for rob in rs["per_robot"]:
        p("")
        p(f"### {rob}")
        p("| case | seed | named by runs 0.." + str(repeat - 1) + " | modal | agreement | modal right | joined "
          "[held out] | joined right |")
        p("|---|---|---|---|---|---|---|---|")
        for g in (g for g in groups if g["robot"] == rob):
            st = g["stats"]
            j = g.get("joined")
            named = ", ".join(_run_label(r) for r in g["runs"])
            if j is None:
                jc = "- (fewer than 2 usable runs)"
            elif "error" in j:
                jc = f"ERROR {j['error']}"
            else:
                jc = f"{st['joined_named']} [{','.join(str(k) for k in j.get('heldout_runs') or [])}]"
            ag = st["agreement"]
            p(f"| {g['case']} | {g['seed']} | {named} | {st['modal'] or '-'} | "
              f"{_fmt(ag) if ag else '-'} | {'-' if st['modal_hit'] is None else ('yes' if st['modal_hit'] else 'no')} | "
              f"{jc} | {'-' if st['joined_hit'] is None else ('yes' if st['joined_hit'] else 'no')} |")
    p("")
    for rob, row in list(rs["per_robot"].items()) + [("OVERALL", rs["overall"])]:
        ma = row["mean_agreement"]
        jo, si, s0 = row["joined"], row["single_runs"], row["single_run0"]
        cmp = [f"{lab} joined {_fmt(jo[k])} vs single runs {_fmt(si[k])} (run 0 {_fmt(s0[k])})"
               for k, lab in (("top1_in_library", "top-1 in-library"), ("first_of_two", "first-of-two"),
                              ("false_positives", "false positives"), ("outside_none", "outside none"))
               if jo[k]["n"] or si[k]["n"]]
        p(f"{rob:16s} mean agreement {'-' if ma is None else f'{ma:.2f}'} over {row['groups_scored']} groups, "
          f"all agree {_fmt(row['all_agree'])}, modal right {_fmt(row['modal_right'])}"
          + (f"; on the {row['groups_joined']} joined groups: " + ", ".join(cmp) if cmp else ""))
    if rs["excluded_runs"]:
        p(f"runs left out of the agreement (unusable data or an error): {len(rs['excluded_runs'])}: " +
          "; ".join(f"{e['robot']}/{e['case']}/s{e['seed']}/r{e['run']} ({e['why']})" for e in rs["excluded_runs"]))
    if rs["groups_not_scored"]:
        p("groups with fewer than 2 usable runs (no agreement): " +
          "; ".join(f"{g['robot']}/{g['case']}/s{g['seed']}" for g in rs["groups_not_scored"]))
    if rs["joined_errors"]:
        p(f"JOINED ERRORS: {len(rs['joined_errors'])}")
        for e in rs["joined_errors"]:
            p(f"  {e['robot']}/{e['case']}/s{e['seed']}: {e['error']}")


def print_report(runs, summ, args, robots, cases, wall, toolkit):
    p = print
    p(f"# diagnose generalization benchmark (independent data: eval/generalization/independent_sim.py)")
    p(f"toolkit: {toolkit}")
    seeds = list(range(args.seed0, args.seed0 + args.seeds))
    p(f"seeds {seeds[0]}..{seeds[-1]} ({len(seeds)} per robot x case); generator tuning used seeds "
      f"{TUNING_SEEDS[0]}..{TUNING_SEEDS[1]} only, so these seeds were never tuned on")
    p(f"logs {args.duration:g} s; {len(runs)} runs, {summ['scored']} scored; wall {wall:.0f} s "
      f"(mean diagnose {summ['seconds_diagnose_mean'] or 0:.1f} s)")
    p("")
    head = "| case | class | " + " | ".join(robots) + " |"
    p(head)
    p("|" + "---|" * (len(robots) + 2))
    lib = library_names()
    for case in cases:
        cls = case_class(case, lib)
        cells = []
        for rob in robots:
            v = summ["table"].get(case, {}).get(rob)
            if not v:
                bad = [r for r in runs if r["robot"] == rob and r["case"] == case]
                cells.append("err" if any("error" in r for r in bad) else ("unusable" if bad else "-"))
                continue
            if cls == "clean":
                fp = v["n"] - v["hits"]
                cell = f"FP {fp}/{v['n']}"
            elif cls == "outside":
                cell = f"none {v['hits']}/{v['n']}, struct {v['structure_named']}/{v['n']}"
            else:
                cell = f"{v['hits']}/{v['n']}"
            got = ",".join(sorted({str(b) + ("" if vd in ("missing_effect", "none") else f" [{vd}]")
                                   for b, vd in zip(v["best"], v["verdicts"])}))
            cells.append(f"{cell} ({got})" if cls != "clean" or v["hits"] < v["n"] else cell)
        p(f"| {case} | {cls} | " + " | ".join(cells) + " |")
    p("")
    p("(in parentheses: d.best.effect, None = no accepted candidate; [verdict] when it is neither missing_effect "
      "nor none)")
    p("")
    for rob, row in summ["per_robot"].items():
        p(f"{rob:16s} top-1 in-library {_fmt(row['top1_in_library'])} "
          f"(named or among the equivalents named: {_fmt(row['top1_within_equivalent'])}), "
          f"first-of-two {_fmt(row['first_of_two'])}, "
          f"false positives {_fmt(row['false_positives'])}, outside none {_fmt(row['outside_none'])}, "
          f"structure named {_fmt(row['outside_structure_named'])}")
    o = summ["overall"]
    p(f"{'OVERALL':16s} top-1 in-library {_fmt(o['top1_in_library'])} "
      f"(named or among the equivalents named: {_fmt(o['top1_within_equivalent'])}), "
      f"first-of-two {_fmt(o['first_of_two'])}, "
      f"false positives {_fmt(o['false_positives'])}, outside none {_fmt(o['outside_none'])}, "
      f"structure named {_fmt(o['outside_structure_named'])}")
    cog = [r for r in runs if r.get("case") == "cogging" and r.get("structure_detail")]
    if cog:
        p("cogging, periods per turn found/true: " + "; ".join(
            f"{r['robot']}/s{r['seed']}: " + ", ".join(f"{j} {v['periods_per_turn_found']}/{v['periods_per_turn_true']:g}"
                                                      for j, v in r["structure_detail"].items()) for r in cog))
    if summ["unusable_data"]:
        p(f"unusable data (not scored): {len(summ['unusable_data'])}: " +
          "; ".join(f"{u['robot']}/{u['case']}/s{u['seed']}" for u in summ["unusable_data"]))
    if summ["errors"]:
        p(f"ERRORS: {len(summ['errors'])}")
        for e in summ["errors"]:
            p(f"  {e['robot']}/{e['case']}/s{e['seed']} [{e['stage']}]: {e['error']}")


def _toolkit_label(root: str) -> str:
    import huminitive_env

    where = str(Path(huminitive_env.__file__).resolve().parent.parent)
    try:
        rev = subprocess.run(["git", "-C", where, "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", where, "status", "--porcelain", "--untracked-files=no", "huminitive_env"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except Exception:
        rev, dirty = "", ""
    lab = f"huminitive_env from {where}"
    if not rev and (Path(where) / "COMMIT").is_file():   # an exported tree (git archive) with its commit noted
        rev = (Path(where) / "COMMIT").read_text().strip()[:12]
    if rev:
        lab += f" (git {rev}{', uncommitted edits in huminitive_env/' if dirty else ''})"
    return lab


def _run_job(out_dir: str, job: dict) -> dict:
    """One ``huminitive_env.jobs`` job: :func:`run_one` of its robot, case and seed (the data folder is not part
    of the job, so a --jobs-dir cache holds across data folders); with ``repeat``, :func:`run_group`."""
    if "repeat" in job:
        return run_group(job["robot"], job["case"], job["seed"], out_dir, job["duration_s"], job["library"],
                         job["repeat"])
    return run_one(job["robot"], job["case"], job["seed"], out_dir, job["duration_s"], job["library"])


def main(argv=None) -> int:
    pre = argparse.ArgumentParser(add_help=False)  # the toolkit tree first: the job runner comes from it
    pre.add_argument("--toolkit-root", default=None)
    _setup_toolkit(pre.parse_known_args(argv)[0].toolkit_root)
    try:
        from huminitive_env.jobs import add_backend_arguments, backend_from_args, job_key, run_jobs
    except ImportError as exc:
        raise SystemExit(f"the toolkit tree has no huminitive_env.jobs ({exc}): run that tree's own "
                         "eval/identify_generalization.py") from None
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help=f"CI subset: robots {','.join(QUICK_ROBOTS)}, cases "
                    f"{','.join(QUICK_CASES)}, 1 seed, 8 s logs")
    ap.add_argument("--json", action="store_true", help="print one strict JSON object (every run + summaries)")
    ap.add_argument("--save-json", metavar="FILE", default=None, help="also write that JSON object to FILE")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--seed0", type=int, default=1000, help="first seed (0..99 were used for tuning; default 1000)")
    ap.add_argument("--robots", default=None, help=f"comma list from {','.join(S.ROBOTS)}")
    ap.add_argument("--cases", default=None, help=f"comma list from {','.join(S.ALL_CASES)}")
    ap.add_argument("--duration", type=float, default=None, help="log length [s] (default 20, --quick 8)")
    ap.add_argument("--out", default=None, help="write the data here (kept) instead of a temporary folder")
    ap.add_argument("--keep-data", action="store_true", help="keep the temporary data folder (its path is printed)")
    ap.add_argument("--workers", type=int, default=1, help="processes (default 1; > 1 uses a process pool), or the "
                    "CPUs of the local Ray with --ray")
    ap.add_argument("--toolkit-root", default=None, help="import huminitive_env from this tree (default: this repo)")
    ap.add_argument("--rescore", metavar="FILE", default=None, help="no runs: re-score and re-print a --save-json file")
    ap.add_argument("--repeat", type=int, default=None, metavar="R",
                    help="R >= 2 runs of each robot x case x seed (same robot, effect and conditions; the excitation "
                    "redrawn), each diagnosed alone and all joined: agreement between runs (JSON key 'repeat'); "
                    f"with --quick: robots {','.join(QUICK_REPEAT_ROBOTS)}, cases {','.join(QUICK_REPEAT_CASES)}")
    add_backend_arguments(ap, workers=False, jobs_dir_help="keep each run's record here as it finishes; a rerun "
                          "with the same folder skips the runs found (default: OUT/jobs with --out, else none)")
    args = ap.parse_args(argv)
    if args.rescore:
        return rescore(args)
    if args.repeat is not None and args.repeat < 2:
        ap.error(f"--repeat needs R >= 2 runs, got {args.repeat}")
    lib = library_names()
    quick_robots, quick_cases = (QUICK_REPEAT_ROBOTS, QUICK_REPEAT_CASES) if args.repeat else (QUICK_ROBOTS, QUICK_CASES)
    robots = args.robots.split(",") if args.robots else (list(quick_robots) if args.quick else list(S.ROBOTS))
    cases = args.cases.split(",") if args.cases else (list(quick_cases) if args.quick else default_cases(lib))
    for r in robots:
        if r not in S.ROBOTS:
            ap.error(f"unknown robot {r!r}; robots: {', '.join(S.ROBOTS)}")
    for c in cases:
        if c not in S.ALL_CASES:
            ap.error(f"unknown case {c!r}; cases: {', '.join(S.ALL_CASES)}")
    skipped = [c for c in cases if case_class(c, lib) is None]
    cases = [c for c in cases if c not in skipped]
    if args.duration is None:
        args.duration = 8.0 if args.quick else 20.0
    out_dir = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="identify_generalization_"))
    out_dir.mkdir(parents=True, exist_ok=True)
    backend = backend_from_args(args)
    lib_list = sorted(lib)
    jobs = [{"key": job_key(r, c, f"s{s}"), "robot": r, "case": c, "seed": s, "duration_s": args.duration,
             "library": lib_list}
            for r in robots for c in cases for s in range(args.seed0, args.seed0 + args.seeds)]
    if args.repeat:
        for job in jobs:
            job.update(key=job["key"] + f"__repeat{args.repeat}", repeat=args.repeat)
    t0 = time.perf_counter()
    finished = []
    show = _progress_group if args.repeat else _progress
    results: list[dict] = run_jobs(functools.partial(_run_job, str(out_dir)), jobs, backend=backend, progress=False,
                                   out_dir=args.jobs_dir or (out_dir / "jobs" if args.out else None),
                                   on_result=lambda job, rec: (finished.append(rec),
                                                               show(rec, len(finished), len(jobs), args.json)))
    wall = time.perf_counter() - t0
    groups = results if args.repeat else None
    runs = [g["runs"][0] for g in groups] if groups else results
    summ = summarize(runs)
    rsumm = _repeat_summary(groups) if groups else None
    toolkit = _toolkit_label(args.toolkit_root or str(REPO))
    if not (args.out or args.keep_data):
        shutil.rmtree(out_dir, ignore_errors=True)
    obj = None
    if args.json or args.save_json:
        obj = {"format": "huminitive-generalization-benchmark", "toolkit": toolkit, "duration_s": args.duration,
               "seeds": list(range(args.seed0, args.seed0 + args.seeds)), "tuning_seeds": list(TUNING_SEEDS),
               "robots": robots, "cases": cases, "skipped_cases": skipped,
               "library": lib_list, "wall_s": wall, "data_dir": str(out_dir) if (args.out or args.keep_data) else None,
               "summary": summ, "runs": runs}
        if groups:
            obj["repeat"] = {"runs_per_group": args.repeat, "summary": rsumm, "groups": groups}
        text = json.dumps(_jsonable(obj), allow_nan=False)
        if args.save_json:
            Path(args.save_json).write_text(text + "\n")
    if args.json:
        print(text)
    else:
        print_report(runs, summ, args, robots, cases, wall, toolkit)
        if groups:
            print_repeat_report(groups, rsumm, args.repeat)
        if skipped:
            print(f"skipped (no library counterpart, not an outside case): {', '.join(skipped)}")
        if args.out or args.keep_data:
            print(f"data: {out_dir}")
    return 1 if summ["errors"] or (rsumm and _repeat_errors(groups)) else 0


def _repeat_summary(groups: list[dict]) -> dict:
    """Score every run and joined diagnosis of the groups (again), attach their stats, and summarize them."""
    for g in groups:
        g["runs"] = [score(r) for r in g["runs"]]
        if g.get("joined"):
            g["joined"] = score(g["joined"])
        g["stats"] = repeat_stats(g)
    return summarize_repeat(groups)


def _repeat_errors(groups: list[dict]) -> bool:
    return any("error" in r for g in groups for r in g["runs"]) or any("error" in (g.get("joined") or {}) for g in groups)


def rescore(args) -> int:
    obj = json.loads(Path(args.rescore).read_text())
    runs = [score(r) for r in obj["runs"]]
    summ = summarize(runs)
    rep = obj.get("repeat")
    rsumm = _repeat_summary(rep["groups"]) if rep else None
    args.duration, args.seeds, args.seed0 = obj["duration_s"], len(obj["seeds"]), obj["seeds"][0]
    if args.json:
        obj.update(runs=runs, summary=summ)
        if rep:
            rep["summary"] = rsumm
        print(json.dumps(_jsonable(obj), allow_nan=False))
    else:
        _setup_toolkit(args.toolkit_root)
        print_report(runs, summ, args, obj["robots"], obj["cases"], obj["wall_s"], obj["toolkit"] + " (re-scored)")
        if rep:
            print_repeat_report(rep["groups"], rsumm, rep["runs_per_group"])
    return 1 if summ["errors"] or (rep and _repeat_errors(rep["groups"])) else 0


def _progress(rec, k, n, quiet_stdout):
    line = (f"[{k}/{n}] {rec['robot']}/{rec['case']}/s{rec['seed']}: " +
            (f"ERROR {rec['error']}" if "error" in rec else
             "unusable data: " + "; ".join(str(x) for x in rec["conditions"].get("rejected_runs") or [])
             if not rec.get("usable", True) else
             f"{rec['verdict']} best={rec['best']} hit={rec.get('hit')} "
             f"({rec.get('seconds_generate', 0):.1f}+{rec.get('seconds_diagnose', 0):.1f} s)"))
    print(line, file=sys.stderr, flush=True)


def _progress_group(group, k, n, quiet_stdout):
    j = group.get("joined")
    named = ", ".join(_run_label(r) for r in group["runs"])
    line = (f"[{k}/{n}] {group['robot']}/{group['case']}/s{group['seed']} x{group['repeat']}: runs {named}; joined " +
            ("-" if j is None else f"ERROR {j['error']}" if "error" in j else
             f"{named_effect(j)} hit={j.get('hit')} ({j.get('seconds_diagnose', 0):.1f} s)"))
    print(line, file=sys.stderr, flush=True)


if __name__ == "__main__":
    sys.exit(main())
