"""Repeat runs of one robot in the generalization benchmark (issue #11: "runs of one robot agree").

The generator (eval/generalization/independent_sim.py) draws run k > 0 of a robot x case x seed with run 0's robot,
hidden effect and conditions and a new excitation realisation; run 0 stays the single-run case bit for bit. The
benchmark's --repeat R diagnoses each run alone and the runs joined, and reports how often the runs agree."""

from __future__ import annotations

import hashlib
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "eval" / "identify_generalization.py"
sys.path.insert(0, str(ROOT / "eval" / "generalization"))

import independent_sim as S  # noqa: E402


def _digest(g) -> tuple:
    return tuple(hashlib.sha256(Path(g[k]).read_bytes()).hexdigest() for k in ("csv", "sidecar"))


def _rows(path: Path, rows) -> list:
    lines = Path(path).read_text().splitlines()
    return [[float(x) for x in lines[i].split(",")] for i in rows]


def test_run0_is_the_single_run_case(tmp_path):
    # the values the generator wrote before repeat runs existed (rows 200 and the last of each CSV): run 0 is that data
    pinned = {("pendulum1", "coulomb", 1000, 4.0): [[0.199, 0.701412715261, 3.57581384522],
                                                     [4.0, 1.10508934697, 4.17459193093]],
              ("double_pendulum", "sensor_offset", 1234, 4.0): [
                  [0.995, 0.934194299822, 1.26323317882, 5.14626267129, 0.851969855168],
                  [4.0, 0.749349614882, 1.09833024413, 3.17075167399, 0.625955153182]]}
    for (robot, case, seed, dur), want in pinned.items():
        a = S.generate(robot, case, seed, tmp_path / "a", duration_s=dur)
        b = S.generate(robot, case, seed, tmp_path / "b", duration_s=dur, run=0)
        assert _digest(a) == _digest(b)
        assert a["csv"].name == f"{robot}__{case}__s{seed}.csv" and b["answer"]["run"] == 0
        got = _rows(a["csv"], [200, -1])
        assert np.allclose(got, want, rtol=1e-7, atol=1e-9), (robot, case, got)
    c0 = S.draw_case(S.ROBOTS["ypp3"], "coulomb+payload", 11, 2.0)
    c1 = S.draw_case(S.ROBOTS["ypp3"], "coulomb+payload", 11, 2.0, run=0)
    assert np.array_equal(c0["dev"], c1["dev"])
    assert c0["rng"].bit_generator.state == c1["rng"].bit_generator.state


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b)
    return a == b


def test_repeat_run_shares_robot_effect_and_conditions_not_the_excitation(tmp_path):
    robot = S.ROBOTS["double_pendulum"]
    c0 = S.draw_case(robot, "coulomb+payload", 4000, 4.0)
    c1 = S.draw_case(robot, "coulomb+payload", 4000, 4.0, run=1)
    assert _same(c0["hidden"], c1["hidden"]) and c1["run"] == 1
    differ = {k for k in c0["cond"] if not _same(c0["cond"][k], c1["cond"][k])}
    assert differ <= {"excitation", "amplitude_rad"}, differ
    assert c0["cond"]["excitation"]["kind"] == c1["cond"]["excitation"]["kind"]
    assert c0["cond"]["excitation"] != c1["cond"]["excitation"]       # a new realisation (coefficients / band / moves)
    assert not np.allclose(c0["dev"], c1["dev"], atol=1e-3)
    g0 = S.generate("double_pendulum", "coulomb+payload", 4000, tmp_path, duration_s=4.0, record=True)
    g1 = S.generate("double_pendulum", "coulomb+payload", 4000, tmp_path, duration_s=4.0, record=True, run=1)
    assert g1["csv"].name == "double_pendulum__coulomb_and_payload__s4000__r1.csv" and g1["answer"]["run"] == 1
    a0, a1 = g0["answer"], g1["answer"]
    assert a0["hidden"] == a1["hidden"]
    for k in ("kp", "ki", "kd", "controller", "bandwidth_hz", "derivative_cutoff_hz", "sample_rate_hz",
              "physics_dt_s", "counts_per_turn", "torque_source", "friction_mode", "torque_noise_frac_of_rms"):
        assert a0["conditions"][k] == a1["conditions"][k], k
    assert a0["noise_std_nm"] == a1["noise_std_nm"]            # the same torque sensor
    assert not np.allclose(g0["sim"]["q"], g1["sim"]["q"], atol=1e-3)


def test_repeat_run_keeps_run0_saturation_limit(tmp_path):
    # the limit is chosen from run 0's pilot run: a repeat run takes it over (a pilot of its own would give another)
    g0 = S.generate("double_pendulum", "saturation", 1000, tmp_path, duration_s=4.0)
    g1 = S.generate("double_pendulum", "saturation", 1000, tmp_path, duration_s=4.0, run=1)
    h0, h1 = (next(h for h in g["answer"]["hidden"] if h["effect"] == "saturation") for g in (g0, g1))
    assert h0["joints"] == h1["joints"] and h0["params"]["limit_nm"] == h1["params"]["limit_nm"]
    assert h0["target_fraction"] == h1["target_fraction"]
    assert h0["clipped_fraction"] != h1["clipped_fraction"]   # (this run's own excitation clips its own share)


def _script():
    spec = importlib.util.spec_from_file_location("identify_generalization_under_test", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_repeat_stats_modal_effect_agreement_and_exclusions():
    G = _script()

    def rec(k, verdict, best, hit, usable=True):
        return {"run": k, "verdict": verdict, "best": best, "hit": hit, "usable": usable,
                "conditions": {"rejected_runs": [] if usable else ["joint range reached"]}}

    g = {"runs": [rec(0, "missing_effect", "viscous", False), rec(1, "missing_effect", "coulomb", True),
                  rec(2, "missing_effect", "coulomb", True), rec(3, "none", None, False, usable=False)],
         "joined": rec(-1, "parameters_drift", "coulomb", False)}
    st = G.repeat_stats(g)
    assert st["named"] == ["viscous", "coulomb", "coulomb", None]
    assert st["modal"] == "coulomb" and st["agreement"] == {"k": 2, "n": 3, "rate": 2 / 3}
    assert st["all_agree"] is False and st["modal_hit"] is True
    assert st["excluded"] == [{"run": 3, "why": "joint range reached"}]
    assert st["joined_named"] == "coulomb [parameters_drift]" and st["joined_hit"] is False
    # a tie goes to the earliest run; one usable run gives no agreement
    st = G.repeat_stats({"runs": [rec(0, "none", None, True), rec(1, "missing_effect", "lag", False)], "joined": None})
    assert st["modal"] == "none" and st["agreement"]["rate"] == 0.5 and st["joined_hit"] is None
    st = G.repeat_stats({"runs": [rec(0, "none", None, True), rec(1, "none", None, True, usable=False)],
                         "joined": None})
    assert st["agreement"] is None and st["modal"] is None


def _strict(text: str):
    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def _repeat_run(tmp_path, *extra):
    tmp_path.mkdir(parents=True, exist_ok=True)
    out = subprocess.run([sys.executable, str(SCRIPT), "--robots", "double_pendulum", "--cases", "coulomb,clean",
                          "--repeat", "2", "--duration", "8", "--json", "--toolkit-root", str(ROOT), *extra],
                         capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    return _strict(out.stdout)


def test_repeat_benchmark_reports_agreement_and_the_joined_diagnosis(tmp_path):
    res = _repeat_run(tmp_path)
    rep = res["repeat"]
    assert rep["runs_per_group"] == 2 and len(rep["groups"]) == 2
    assert [r["run"] for r in res["runs"]] == [0, 0]          # the ordinary summary: run 0 of each group
    o = rep["summary"]["overall"]
    assert o["groups_scored"] == 2 and 0.0 < o["mean_agreement"] <= 1.0
    assert 0 <= o["all_agree"]["k"] <= o["all_agree"]["n"] == 2
    for g in rep["groups"]:
        st = g["stats"]
        assert [r["run"] for r in g["runs"]] == [0, 1]
        assert len(st["named"]) == 2 and st["agreement"]["n"] == 2
        assert st["agreement"]["k"] == sum(n == st["modal"] for n in st["named"])
        j = g["joined"]
        assert "error" not in j and j["runs_joined"] == [0, 1] and j["heldout_runs"] == [1]
        assert j["verdict"] in ("missing_effect", "none", "parameter_off", "parameters_drift")
        assert isinstance(st["joined_hit"], bool)
    # the joined diagnosis is compared with the single runs on the same groups
    assert o["joined"]["top1_in_library"]["n"] == 1 and o["single_runs"]["top1_in_library"]["n"] == 2
    assert o["joined"]["false_positives"]["n"] == 1 and o["single_run0"]["false_positives"]["n"] == 1


@pytest.mark.slow
def test_repeat_benchmark_serial_and_two_workers_agree(tmp_path):
    def strip(o):
        if isinstance(o, dict):
            return {k: strip(v) for k, v in o.items() if not k.startswith("seconds") and k not in ("csv", "wall_s")}
        if isinstance(o, list):
            return [strip(v) for v in o]
        return o

    a = _repeat_run(tmp_path / "a")
    b = _repeat_run(tmp_path / "b", "--workers", "2")
    assert strip(a["repeat"]) == strip(b["repeat"])
