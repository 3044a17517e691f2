"""huminitive_env.identify: file format, validation, CLI contract, and the loop's proofs that
are not per effect (no false positive, two effects in two rounds, a user effect outside the
library, a parameter of an existing effect off, a user's own MJCF, the identified model file).

Per-effect proofs are in test_identify_effects.py and test_identify_effects2.py.
"""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from huminitive_env.identify import (
    Coulomb, Effect, Measurement, MeasurementError, Model, Param, diagnose, fit, identify_loop, load_plugin,
    make_data,
)
from huminitive_env.identify.cli import main
from huminitive_env.identify.diagnose import DEFAULT_CANDIDATES
from huminitive_env.identify.compare import compare
from huminitive_env.identify.residual import Bundle

DUR = 8.0


@pytest.fixture(scope="module")
def clean():
    """8 s of data with no hidden effect (built-in arm, rigid body)."""
    meas, ans, truth = make_data("none", seed=5, duration_s=DUR)
    return meas, ans


@pytest.fixture()
def saved(tmp_path, clean):
    meas, _ = clean
    p = tmp_path / "run.csv"
    meas.save(p)
    return p


# ---------------------------------------------------------------------------------- format
def test_roundtrip(saved, clean):
    m = Measurement.load(saved)
    assert m.joints == clean[0].joints
    assert m.input == "setpoint" and m.controller["type"] == "pid"
    np.testing.assert_allclose(m.q, clean[0].q, atol=1e-9)
    np.testing.assert_allclose(m.tau, clean[0].tau, rtol=1e-8, atol=1e-9)
    side = json.loads(saved.with_suffix(".json").read_text())
    assert side["format"] == "huminitive-measurement" and side["version"] == 1
    assert side["units"] == {"t": "s", "q": "rad", "tau": "N m", "q_ref": "rad"}


def _rewrite(path: Path, fn):
    lines = path.read_text().splitlines()
    path.write_text("\n".join(fn(lines)) + "\n")


def _expect(path, *words):
    with pytest.raises(MeasurementError) as e:
        Measurement.load(path)
    msg = str(e.value)
    for w in words:
        assert w in msg, msg
    return msg


def test_missing_column(saved):
    def drop(lines):
        header = lines[0].split(",")
        k = header.index("q_elbow")
        return [",".join(c for i, c in enumerate(l.split(",")) if i != k) for l in lines]

    _rewrite(saved, drop)
    _expect(saved, "run.csv", "missing column q_elbow")


def test_nan(saved):
    def nan(lines):
        row = lines[17].split(",")
        row[3] = "nan"
        lines[17] = ",".join(row)
        return lines

    _rewrite(saved, nan)
    _expect(saved, "column q_elbow", "row 17", "not a finite number")


def test_time_not_increasing(saved):
    def swap(lines):
        lines[40], lines[41] = lines[41], lines[40]
        return lines

    _rewrite(saved, swap)
    _expect(saved, "column t", "not increasing", "row 41")


def test_wrong_units(saved):
    side = saved.with_suffix(".json")
    d = json.loads(side.read_text())
    d["units"]["q"] = "deg"
    side.write_text(json.dumps(d))
    _expect(saved, "units.q", "deg", "rad")


def test_degrees_values_refused(saved):
    def deg(lines):
        header = lines[0].split(",")
        k = header.index("q_shoulder")
        out = [lines[0]]
        for l in lines[1:]:
            row = l.split(",")
            row[k] = repr(math.degrees(float(row[k])))
            out.append(",".join(row))
        return out

    _rewrite(saved, deg)
    _expect(saved, "q_shoulder", "degrees")


def test_too_short(tmp_path, clean):
    p = tmp_path / "short.csv"
    clean[0].slice(0, 300).save(p)
    _rewrite(p, lambda lines: lines[:150])
    _expect(p, "too short", "149 samples")


def test_unknown_joint(saved):
    def rename(lines):
        lines[0] = lines[0].replace("q_wrist", "q_thumb")
        return lines

    _rewrite(saved, rename)
    _expect(saved, "q_thumb", "unknown joint 'thumb'")
    # a joint the sidecar lists but the model lacks
    _rewrite(saved, lambda lines: [lines[0].replace("q_thumb", "q_wrist")] + lines[1:])
    side = saved.with_suffix(".json")
    d = json.loads(side.read_text())
    d["joints"] = ["yaw", "shoulder", "elbow", "thumb"]
    side.write_text(json.dumps(d))
    txt = saved.read_text().replace("_wrist", "_thumb")
    saved.write_text(txt)
    m = Measurement.load(saved)
    with pytest.raises(MeasurementError, match="unknown joint.*thumb"):
        Bundle(Model(), m)


def test_missing_sidecar_and_bad_version(saved):
    side = saved.with_suffix(".json")
    d = json.loads(side.read_text())
    d["version"] = 7
    side.write_text(json.dumps(d))
    _expect(saved, "version", "7")
    side.unlink()
    _expect(saved, "sidecar run.json not found")


def test_cli_errors_write_nothing(saved, tmp_path, capsys):
    _rewrite(saved, lambda lines: lines[:1] + [lines[1].replace(lines[1].split(",")[2], "abc", 1)] + lines[2:])
    out_model, out_html = tmp_path / "m.json", tmp_path / "r.html"
    assert main(["fit", str(saved), "--add", "coulomb", "--out", str(out_model)]) == 2
    assert main(["report", str(saved), "--out", str(out_html)]) == 2
    assert main(["diagnose", str(saved), "--json"]) == 2
    captured = capsys.readouterr()
    assert "row 1" in captured.err and "not a number" in captured.err
    assert json.loads(captured.out.strip().splitlines()[-1])["error"]
    assert not out_model.exists() and not out_html.exists()
    # make-data with a bad effect name writes nothing either
    bad = tmp_path / "bad.csv"
    assert main(["make-data", "--hidden", "warp_drive", "--seed", "1", "--out", str(bad)]) == 2
    assert not bad.exists() and not bad.with_suffix(".json").exists()
    assert list(tmp_path.glob(".*")) == []  # no temporary files left behind


# ---------------------------------------------------------------------------------- CLI
@pytest.mark.parametrize("cmd", ["effects", "make-data", "compare", "diagnose", "fit", "report"])
def test_help(cmd, capsys):
    with pytest.raises(SystemExit) as e:
        main([cmd, "--help"])
    assert e.value.code == 0
    assert "--json" in capsys.readouterr().out


def test_effects_json(capsys):
    assert main(["effects", "--json"]) == 0
    table = json.loads(capsys.readouterr().out)["effects"]
    names = {e["name"] for e in table}
    assert {"coulomb", "stribeck", "viscous", "payload", "link_mass", "armature", "lag", "delay", "saturation",
            "sensor_offset", "backlash", "elasticity"} <= names
    for e in table:
        assert e["description"] and e["signature"]
        for p in e["parameters"]:
            assert p["unit"] and p["lower"] < p["upper"]


def test_cli_make_data_and_diagnose_json(tmp_path, capsys):
    out = tmp_path / "run.csv"
    assert main(["make-data", "--hidden", "viscous", "--seed", "3", "--duration", str(DUR), "--out", str(out),
                 "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert Path(info["answer"]).name == "run.answer.json"
    answer = json.loads(Path(info["answer"]).read_text())
    assert answer["hidden"][0]["effect"] == "viscous"
    assert "viscous" not in out.read_text() and "viscous" not in out.with_suffix(".json").read_text()
    assert main(["diagnose", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["missing_effect_found"] is True
    c = d["candidates"][0]
    assert c["effect"] == "viscous"
    for key in ("effect", "joints", "params", "intervals", "heldout_error_reduction", "delta_bic"):
        assert key in c
    assert isinstance(c["joints"], list) and c["joints"]
    assert 0.9 < c["heldout_error_reduction"] <= 1.0 and c["delta_bic"] < -10
    truth = answer["hidden"][0]["params"]["coeff_nms_per_rad"]
    for j, v in c["params"]["coeff_nms_per_rad"].items():
        lo, hi = c["intervals"]["coeff_nms_per_rad"][j]
        assert lo < v < hi
        assert abs(v - truth[j]) < 0.1 * truth[j]
    # compare --json and fit --out: the identified model file loads and is better held-out
    assert main(["compare", str(out), "--json", "--modes", "inverse,closed_loop"]) == 0
    comp = json.loads(capsys.readouterr().out)
    assert set(comp["modes"]) == {"inverse", "closed_loop"}
    model_file = tmp_path / "identified.json"
    assert main(["fit", str(out), "--add", "viscous", "--out", str(model_file), "--json"]) == 0
    f = json.loads(capsys.readouterr().out)
    assert f["ladder"][1]["mean_heldout_fit_percent"] > f["ladder"][0]["mean_heldout_fit_percent"] + 10
    # the simulated error a step is kept by (geometric mean over the windows) falls with the missing friction added
    gm = [s["heldout_sim_window_gm_rmse_rad"] for s in f["ladder"]]
    assert all(gm[1][j] < gm[0][j] for j in gm[0]), gm
    m = Model.load(model_file)
    assert m.effect_names() == ["viscous"]


# ---------------------------------------------------------------------------------- proofs
@pytest.mark.parametrize("seed", [5, 11])
def test_no_false_positive(seed, clean):
    meas = clean[0] if seed == 5 else make_data("none", seed=seed, duration_s=DUR)[0]
    d = diagnose(meas, Model())
    assert not d.missing_effect_found
    assert d.verdict == "none", d.message
    assert not any(c.accepted for c in d.candidates)
    assert "no effect in the library explains the residual" in d.message


def test_two_hidden_effects_two_rounds():
    meas, ans, truth = make_data("coulomb,payload", seed=3, duration_s=DUR)
    loop = identify_loop(meas, Model(), max_rounds=3, closed_loop=False)
    assert sorted(loop.added) == ["coulomb", "payload"]
    assert [d.verdict for d in loop.rounds[:2]] == ["missing_effect", "missing_effect"]
    assert loop.rounds[-1].verdict == "none"
    fits = [s.mean_heldout_fit_percent for s in loop.ladder]
    assert fits[0] < fits[1] < fits[2] and fits[2] > 95
    m = loop.model.get("payload").values["mass_kg"]
    assert abs(m - ans["hidden"][1]["params"]["mass_kg"]) < 0.05 * ans["hidden"][1]["params"]["mass_kg"]


COGGING = textwrap.dedent('''
    import numpy as np
    from huminitive_env.identify import Effect, Param, register_effect

    @register_effect
    class Cogging(Effect):
        """Motor cogging: a torque periodic in the joint angle, tau = -A sin(12 q)."""
        name = "cogging"
        description = "Cogging torque -A sin(12 q) of a permanent-magnet motor."
        signature = "Residual periodic in the joint angle, 12 periods per turn."
        params = (Param("amplitude_nm", "N m", -5.0, 5.0, 0.0, "cogging amplitude A"),)

        def passive_torque(self, q, qd, ctx, p):
            out = np.zeros(np.shape(q))
            i = self.idx(ctx)
            out[..., i] = -p["amplitude_nm"] * np.sin(12 * np.asarray(q)[..., i])
            return out
''')


def test_user_effect_outside_library(tmp_path, capsys):
    plugin = tmp_path / "cogging.py"
    plugin.write_text(COGGING)
    mod = load_plugin(plugin)
    meas, _, _ = make_data([mod.Cogging(joints=["elbow"], amplitude_nm=0.1)], seed=2, duration_s=DUR)
    d = diagnose(meas, Model(), candidates=DEFAULT_CANDIDATES)  # library only
    assert not d.missing_effect_found and not any(c.accepted for c in d.candidates)
    assert "no effect in the library explains the residual" in d.message
    assert any("periodic in q_elbow, 12 periods per turn" in s for s in d.structure_text), d.structure_text
    # the user adds the class: it is accepted and the error falls
    out = fit(meas, Model(), [mod.Cogging(joints=["elbow"])])
    a = out.model.get("cogging").values["amplitude_nm"][0]
    assert abs(a - 0.1) < 0.01
    before = compare(meas, Model(), ["inverse"]).modes["inverse"].per_joint["elbow"]["rmse"]
    after = compare(meas, out.model, ["inverse"]).modes["inverse"].per_joint["elbow"]["rmse"]
    assert after < 0.2 * before
    # and through the command line: a --plugin effect is a candidate by default, beside the library
    csv = tmp_path / "cog.csv"
    meas.save(csv)
    assert main(["diagnose", str(csv), "--plugin", str(plugin), "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["missing_effect_found"] and j["candidates"][0]["effect"] == "cogging"
    assert j["candidates"][0]["joints"] == ["elbow"]
    assert {"coulomb", "lag", "cogging"} <= {c["effect"] for c in j["candidates"]}


def test_parameter_of_existing_effect_off():
    truth_nominal = Model(effects=[Coulomb(torque_nm=0.1)])
    meas, ans, truth = make_data("none", seed=4, duration_s=DUR, nominal=truth_nominal)
    wrong = Model(effects=[Coulomb(torque_nm={"yaw": 0.1, "shoulder": 0.1, "elbow": 0.03, "wrist": 0.1})])
    d = diagnose(meas, wrong)
    assert d.verdict == "parameter_off", d.message
    assert not d.missing_effect_found
    best = d.best
    assert best.action == "retune" and best.effect == "coulomb"
    offs = {o["joint"]: o for o in best.off_parameters}
    assert "elbow" in offs and offs["elbow"]["parameter"] == "torque_nm"
    assert abs(offs["elbow"]["fitted"] - 0.1) < 0.01
    assert "parameters of the existing effect coulomb are off" in d.message


ROBOT = """
<mujoco model="two_link">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <default>
    <joint type="hinge" damping="0.05" solreffriction="0.004 1" solimpfriction="0.9999 0.9999 0.001 0.5 2"/>
    <geom type="capsule" contype="0" conaffinity="0" density="2700"/>
  </default>
  <worldbody>
    <body name="l1" pos="0 0 0.5">
      <joint name="j_a" axis="0 1 0" range="-2 2"/>
      <geom fromto="0 0 0 0.3 0 0" size="0.03"/>
      <body name="l2" pos="0.3 0 0">
        <joint name="j_b" axis="0 1 0" range="-2.5 2.5"/>
        <geom fromto="0 0 0 0.25 0 0" size="0.02"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="m_a" joint="j_a" ctrlrange="-30 30"/>
    <motor name="m_b" joint="j_b" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
"""


def test_users_own_mjcf(tmp_path, capsys):
    xml = tmp_path / "robot.xml"
    xml.write_text(ROBOT)
    out = tmp_path / "r.csv"
    assert main(["make-data", "--model", str(xml), "--hidden", "coulomb", "--seed", "1", "--duration", str(DUR),
                 "--out", str(out)]) == 0
    capsys.readouterr()
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["joints"] == ["j_a", "j_b"]
    assert main(["diagnose", str(out), "--model", str(xml), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["candidates"][0]["effect"] == "coulomb" and d["missing_effect_found"]
    # the built-in arm does not fit this file
    assert main(["diagnose", str(out)]) == 2
    assert "unknown joint" in capsys.readouterr().err


def test_identified_model_loads_into_armsim(tmp_path):
    from huminitive_env.arm import ArmSim
    from huminitive_env.identify.effects import Armature, Payload, Stribeck, Viscous

    m = Model(effects=[Coulomb(torque_nm=0.2), Stribeck(peak_nm=0.05, decay_s_per_rad=10.0),
                       Viscous(coeff_nms_per_rad=1.5), Payload(mass_kg=0.3), Armature(inertia_kgm2=0.01)])
    path = m.save(tmp_path / "identified.json")
    m2 = Model.load(path)
    assert m2.describe() == m.describe()
    params = m2.arm_params()
    fr = params.friction_for("elbow")
    assert fr.coulomb_torque_nm == pytest.approx(0.2) and fr.breakaway_torque_nm == pytest.approx(0.25)
    assert fr.viscous_coeff_nms_per_rad == pytest.approx(1.5)
    xml = m2.to_mjcf(tmp_path / "identified.xml")
    sim = ArmSim(params=params, xml_path=xml)
    assert sim.model.body_subtreemass[1] == pytest.approx(Model().ctx.model.body_subtreemass[1] + 0.3, rel=1e-6)
    assert sim.model.dof_armature[sim.dofs] == pytest.approx(0.01)
    sim.step([0.0, 0.0, 0.0, 0.0], n_substeps=5)
    assert np.all(np.isfinite(sim.qpos()))


def test_report_is_self_contained(saved, tmp_path, capsys):
    out = tmp_path / "report.html"
    figs = tmp_path / "figs"
    assert main(["report", str(saved), "--out", str(out), "--no-loop", "--json", "--figures", str(figs)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["verdict"] == "none"
    html = out.read_text()
    n_img = html.count("src='data:image/png;base64,")
    assert n_img >= 5
    # --figures writes the same plots as PNG files, one per embedded image
    assert sorted(p.name for p in figs.iterdir()) == sorted(Path(f).name for f in info["figures"])
    assert len(info["figures"]) == n_img and (figs / "failure_map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "http://" not in html and "https://" not in html and "<script" not in html
    for section in ("Compare", "Failure map", "Residual whiteness", "Which effect is missing?"):
        assert section in html


def test_rollout_refit_recovers_payload():
    from huminitive_env.identify.fit import refine_rollout
    from huminitive_env.identify.effects import Payload

    meas, ans, truth = make_data("payload", seed=1, duration_s=6.0)
    start = Model(effects=[Payload(mass_kg=0.1)])
    out = refine_rollout(meas, start, duration_s=4.0, max_nfev=8)
    m_true = ans["hidden"][0]["params"]["mass_kg"]
    assert abs(out.model.get("payload").values["mass_kg"] - m_true) < 0.02 * m_true
