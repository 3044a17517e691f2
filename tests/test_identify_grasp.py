"""Grasp data as a first-class citizen of the identification loop (issue #4, grasp part).

The rig (``builtin:huminitive_grasp_rig``) is the paper's three-finger grasp (Table 5) in joint
space, built from GraspParams; the grasp effects are eq. 6's power-law contact friction and a
pad stiffness/damping error. Data: 8 s at 500 Hz from make-data (grip-force schedule with
dither, reciprocating lift stroke, 1 um encoders, 0.005 N force ripple).

Bounds (measured margins in docs/identify.md, "Grasp data"):
* refit: held-out inverse-dynamics RMS on every joint <= 1.2 x the true model's + 1e-4 N;
* parameters: contact friction mu and m within 5 %; pad stiffness/damping errors within 5 %.
"""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from huminitive_env.identify import Model, diagnose, fit, make_data
from huminitive_env.identify.cli import main
from huminitive_env.identify.effects_grasp import ContactFriction
from huminitive_env.identify.failure import failure_map
from huminitive_env.identify.grasp_rig import (GRASP_RIG, LIFT_JOINT, PAD_JOINTS, contact_phases, grasp_rig_model,
                                               is_grasp_model, joint_damping)
from huminitive_env.identify.residual import Bundle
from huminitive_env.identify.sim import Plant
from huminitive_env.params import GraspParams

DURATION_S = 8.0
FLOOR_FACTOR = 1.2
FLOOR_ABS_N = 1e-4
PARAM_TOL = 0.05


def heldout_rms(model, meas):
    b = Bundle(model, meas)
    _, test = b.split()
    r = b.base_residual()
    return np.sqrt(np.mean(r[test] ** 2, axis=0))


@pytest.fixture(scope="module")
def nominal():
    return grasp_rig_model("none")


@pytest.fixture(scope="module")
def friction_data(nominal):
    return make_data("contact_friction", seed=1, duration_s=DURATION_S, nominal=nominal)


# ----------------------------------------------------------------------------- the rig
def test_rig_is_built_from_the_parameter_layer():
    g = GraspParams()
    m = Model(GRASP_RIG).ctx.model
    assert tuple(Model(GRASP_RIG).ctx.joints) == PAD_JOINTS + (LIFT_JOINT,)
    for jn, f in zip(PAD_JOINTS, g.fingers):
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, jn)
        assert m.jnt_stiffness[jid] == pytest.approx(f.stiffness_n_per_m)
        assert joint_damping(m, jid) == pytest.approx(f.damping_ns_per_m)  # half joint, half tendon
        assert m.body_mass[m.jnt_bodyid[jid]] == pytest.approx(f.mass_kg)
    lid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, LIFT_JOINT)
    assert m.body_mass[m.jnt_bodyid[lid]] == pytest.approx(g.object_mass_kg)
    assert joint_damping(m, lid) == pytest.approx(sum(f.interface_damping_ns_per_m for f in g.fingers))
    assert m.opt.gravity[2] == pytest.approx(-g.gravity_m_s2)
    assert is_grasp_model(Model(GRASP_RIG).ctx) and not is_grasp_model(Model().ctx)


def test_contact_friction_holds_below_and_slides_above_eq6():
    """Constant grip forces F_i; a pull P on the object: with contact_friction the object sticks
    while |P - Mo g| < mu sum F_i^m (eq. 6) and slides beyond; the static pad compression is F/Ks."""
    g = GraspParams()
    mu, m_exp = 0.8, 0.4
    model = grasp_rig_model("none").plus(ContactFriction(mu=mu, m=m_exp))
    plant = Plant(model, 0.002)
    grip = np.array([0.5, 1.0, 2.0])
    bound = mu * np.sum(grip ** m_exp)
    weight = g.object_mass_kg * g.gravity_m_s2
    n = 1500
    for excess, moves in ((0.9, False), (1.1, True)):
        torque = np.zeros((n, 4))
        torque[:, :3] = grip
        torque[:, 3] = weight + excess * bound
        rec = plant.run(n, torque=torque, q0=np.zeros(4))
        ks = np.array([f.stiffness_n_per_m for f in g.fingers])
        np.testing.assert_allclose(rec.q_link[-1, :3], grip / ks, rtol=1e-3)  # static pads: x = F / Ks
        # let the pads settle (first 0.5 s) before judging the object
        dz = rec.q_link[-1, 3] - rec.q_link[500, 3]
        if moves:
            # sliding: (P - Mo g - F) = (excess - 1) F against the interface damping sum Rf
            v_term = (excess - 1) * bound / sum(f.interface_damping_ns_per_m for f in g.fingers)
            assert dz / (0.002 * (n - 500)) == pytest.approx(v_term, rel=0.05)
        else:
            assert abs(dz) < 2e-5


# ------------------------------------------------------------------------ proofs
def test_hidden_contact_friction_found_and_refit(friction_data, nominal):
    meas, answer, truth = friction_data
    d = diagnose(meas, nominal)
    assert d.verdict == "missing_effect" and d.best.effect == "contact_friction"
    assert d.candidates[0].effect == "contact_friction"
    assert LIFT_JOINT in d.best.joints
    out = fit(meas, nominal, ["contact_friction"], refit_existing=True)
    floor = heldout_rms(truth, meas)
    got = heldout_rms(out.model, meas)
    assert np.all(got <= FLOOR_FACTOR * floor + FLOOR_ABS_N), (got, floor)
    hid = answer["hidden"][0]["params"]
    fitted = out.model.get("contact_friction").values
    for k in ("mu", "m"):
        assert fitted[k] == pytest.approx(hid[k], rel=PARAM_TOL)
    # the gripper contact phases partition the samples; the missing friction's error is not in "no contact"
    b = Bundle(nominal, meas)
    phases = [(lab, m_[b.valid]) for lab, m_ in contact_phases(b)]
    assert len(phases) == 4
    np.testing.assert_array_equal(np.sum([m_ for _, m_ in phases], axis=0), 1)
    fm = failure_map(b.base_residual()[b.valid], b.q[b.valid], b.qd[b.valid], b.qdd[b.valid], b.u_smooth[b.valid],
                     b.t[b.valid], list(b.ctx.joints), extra_regions=phases, top=100)
    lift = {r["region"].split("'")[1]: r for r in fm[LIFT_JOINT]["regions"] if r["region"].startswith("gripper")}
    assert lift["no contact"]["error_share"] < 0.5 * lift["no contact"]["sample_share"]
    assert lift["sliding"]["error_share"] + lift["holding, object stuck"]["error_share"] > 0.5
    # the diagnosis words the slide joints' regions in their own units (m, m/s, N), not rad
    texts = [r["region"] for r in d.failure[LIFT_JOINT]["regions"]] + [d.failure[LIFT_JOINT]["summary"]]
    assert not any("rad" in x for x in texts), texts


def test_hidden_pad_viscoelastic_found_and_refit(nominal):
    meas, answer, truth = make_data("pad_viscoelastic", seed=2, duration_s=DURATION_S, nominal=nominal)
    d = diagnose(meas, nominal)
    assert d.verdict == "missing_effect" and d.best.effect == "pad_viscoelastic"
    assert set(d.best.joints) == set(PAD_JOINTS)
    out = fit(meas, nominal, ["pad_viscoelastic"], refit_existing=True)
    floor = heldout_rms(truth, meas)
    got = heldout_rms(out.model, meas)
    assert np.all(got <= FLOOR_FACTOR * floor + FLOOR_ABS_N), (got, floor)
    hid = answer["hidden"][0]["params"]
    fitted = out.model.get("pad_viscoelastic").to_dict()["params"]
    for k in ("stiffness_error_frac", "damping_error_frac"):
        for j in PAD_JOINTS:
            assert fitted[k][j] == pytest.approx(hid[k][j], rel=PARAM_TOL)


def test_no_hidden_effect_no_false_positive(nominal):
    meas, _, _ = make_data("none", seed=3, duration_s=DURATION_S, nominal=nominal)
    d = diagnose(meas, nominal)
    assert d.verdict == "none", d.message
    assert not any(c.accepted for c in d.candidates)


def test_wrong_exponent_is_parameter_off(nominal):
    """Truth m = 0.3 (FingerParams' human-like pad); the model has linear contact friction (m = 1)."""
    meas, _, _ = make_data("contact_friction:mu=0.9:m=0.3", seed=4, duration_s=DURATION_S, nominal=nominal)
    wrong = nominal.plus(ContactFriction(mu=0.9, m=1.0))
    d = diagnose(meas, wrong)
    assert d.verdict == "parameter_off", d.message
    assert d.best.effect == "contact_friction" and d.best.action == "retune"
    off = {o["parameter"] for o in d.best.off_parameters}
    assert "m" in off
    assert d.best.params["m"] == pytest.approx(0.3, abs=0.1)


def test_grasp_effects_are_skipped_on_arm_models():
    """On the arm (no pads) the grasp effects cannot be evaluated (diagnose skips them) and the
    failure map has no contact phases."""
    meas, _, _ = make_data("none", seed=0, duration_s=1.0)
    model = Model()
    b = Bundle(model, meas, jacobians=False)
    for name in ("contact_friction", "pad_viscoelastic"):
        e = model.plus(__import__("huminitive_env.identify", fromlist=["get_effect"]).get_effect(name)()).effects[-1]
        with pytest.raises(ValueError, match="not a grasp model"):
            e.dry_friction(b, e.values) if name == "contact_friction" else e.id_torque(b, e.values)
    assert contact_phases(b) == []


# ----------------------------------------------------------------------------- CLI
def test_cli_grasp_loop(tmp_path, capsys, friction_data):
    out = tmp_path / "run.csv"
    assert main(["make-data", "--rig", "grasp", "--hidden", "pad_viscoelastic", "--seed", "5", "--duration", "6",
                 "--out", str(out), "--json"]) == 0
    made = json.loads(capsys.readouterr().out)
    assert made["joints"] == list(PAD_JOINTS) + [LIFT_JOINT]
    assert json.loads((tmp_path / "run.json").read_text())["model"] == GRASP_RIG
    # the sidecar names the built-in model: no --model needed downstream
    assert main(["diagnose", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["best"] == "pad_viscoelastic"
    model_file = tmp_path / "identified.json"
    assert main(["fit", str(out), "--add", "pad_viscoelastic", "--out", str(model_file), "--json"]) == 0
    f = json.loads(capsys.readouterr().out)
    assert f["model"]["mjcf"] == GRASP_RIG
    loaded = Model.load(model_file)
    assert loaded.ctx.name == GRASP_RIG and loaded.get("pad_viscoelastic") is not None
