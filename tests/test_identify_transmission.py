"""Transmission effects (elasticity, backlash) in simulation, and their identification on data the toolkit did not
make (the generalization benchmark's independent simulator, eval/generalization/independent_sim.py).

Two failures these tests pin down: a fitted compliance of ~1e-16 on a joint the effect does not act on became a
spring of ~1e15 N m/rad that no step resolves (the simulation check diverged and rejected the right effect), and a
rotor inertia on a wrist was judged unidentifiable because its Jacobian column was compared in kg m^2 with the
shoulder's."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from huminitive_env.identify import Measurement, Model, diagnose
from huminitive_env.identify.effects import ROTOR_MAX_SUBSTEPS, ROTOR_OMEGA_H, get_effect
from huminitive_env.identify.sim import Plant

ROOT = Path(__file__).resolve().parents[1]
DT = 1 / 250


def _model(name, **values):
    arm = Model()
    eff = get_effect(name).on_model(arm.ctx)
    return arm, arm.with_effects([eff.with_values({k: np.asarray(v, float) for k, v in values.items()})])


def _swing(model, n=200):
    plant = Plant(model, DT)
    u = np.tile(0.3 * np.sin(np.linspace(0, 6, n))[:, None], (1, plant.ctx.n_joints))
    rec = plant.run(n, torque=plant.holding_torque(plant.ctx.home) + u, q0=plant.ctx.home)
    return plant, rec


@pytest.mark.parametrize("name,values", [
    ("elasticity", {"compliance_rad_per_nm": [1e-16, 0.0, 2e-16, 0.0], "rotor_inertia_kgm2": [0.01, 0.02, 0.0, 0.004]}),
    ("backlash", {"half_gap_rad": [1e-16, 0.0, 1e-9, 0.0], "rotor_inertia_kgm2": [0.01, 0.02, 0.0, 0.004]}),
])
def test_a_negligible_transmission_is_its_rotor_as_armature(name, values):
    """No compliance (or gap) worth a spring: the rotor is plain armature, and the simulation is the armature
    model's (to 1e-9 rad over 0.8 s)."""
    arm, model = _model(name, **values)
    _, arm_j = _model("armature", inertia_kgm2=values["rotor_inertia_kgm2"])
    plant, rec = _swing(model)
    assert not plant.ctx.rotor_of, "no rotor body for a rigid transmission"
    _, ref = _swing(arm_j)
    assert not rec.diverged and np.all(np.isfinite(rec.q_meas))
    np.testing.assert_allclose(rec.q_meas, ref.q_meas, atol=1e-9)


def test_a_stiff_spring_gets_the_substeps_its_resonance_needs():
    """A spring of 500 N m/rad behind a massless rotor on a 1-DOF pendulum: the rotor is made just heavy enough for
    the step (omega h <= ROTOR_OMEGA_H at <= ROTOR_MAX_SUBSTEPS steps per sample), and the motion converges: after
    the first 20 ms, 8x finer steps move it by less than 5 % of what the spring itself changes against a rigid
    joint."""
    base = Model(str(ROOT / "eval" / "generalization" / "robots" / "pendulum1.xml"), joints=["pivot"])
    eff = get_effect("elasticity").on_model(base.ctx).with_values(
        {"compliance_rad_per_nm": np.array([2e-3]), "rotor_inertia_kgm2": np.array([0.0])})
    model = base.with_effects([eff])

    def run(plant):
        u = 0.5 * np.sin(np.linspace(0, 6, 200))[:, None]
        return plant.run(200, torque=plant.holding_torque(np.array([0.5])) + u, q0=np.array([0.5])).q_meas

    plant = Plant(model, DT)
    omega = plant.ctx.rotor_omega["pivot"]
    assert omega * DT > 1.0, "the test's spring must need substeps at all"
    assert plant.substeps <= ROTOR_MAX_SUBSTEPS and omega * DT / plant.substeps <= ROTOR_OMEGA_H + 1e-12
    q = run(plant)
    assert np.all(np.isfinite(q))
    spring = np.abs(q - run(Plant(base, DT))).max()
    assert spring > 1e-3
    # after the start transient (the spring starts unloaded and rings at its resonance for a few ms)
    assert np.abs(q - run(Plant(model, DT, substeps=8 * plant.substeps)))[5:].max() < 0.05 * spring


def _independent(robot, case, seed, tmp_path):
    sys.path.insert(0, str(ROOT / "eval" / "generalization"))
    try:
        import independent_sim as S
    finally:
        sys.path.pop(0)
    out = S.generate(robot, case, seed, str(tmp_path), duration_s=20.0)
    r = S.ROBOTS[robot]
    return Measurement.load(out["csv"]), Model(r.model_mjcf, joints=list(r.joints)), out["answer"]


@pytest.mark.slow
@pytest.mark.parametrize("robot,case,seed", [("ur5e", "elasticity", 0), ("ypp3", "elasticity", 1),
                                             ("ypp3", "backlash", 0)])
def test_transmission_named_on_independent_data(robot, case, seed, tmp_path):
    """Seeds of the tuning range (0..99) that failed before these fixes: UR5e wrist elasticity (a rotor of 0.012 kg
    m^2 frozen as unidentifiable) and the yaw-pitch-pitch arm (the candidate's simulation diverged)."""
    meas, model, ans = _independent(robot, case, seed, tmp_path)
    d = diagnose(meas, model)
    assert d.verdict == "missing_effect" and d.best.effect == case, d.message
    hidden = ans["hidden"][0]
    truth_joints = set(hidden["joints"])
    assert truth_joints <= set(d.best.joints), (d.best.joints, truth_joints)
    assert d.best.sim_check and d.best.sim_check["improved"], d.best.sim_check
    # the rotor inertia of the hidden joints is recovered within 25 %
    got = d.best.params["rotor_inertia_kgm2"]
    for j in truth_joints:
        true_j = hidden["params"]["rotor_inertia_kgm2"][j]
        assert got[j] == pytest.approx(true_j, rel=0.25), (j, got[j], true_j)


@pytest.mark.parametrize("name,values", [
    ("elasticity", {"compliance_rad_per_nm": [0.0, 2e-3, 0.0, 0.0], "rotor_inertia_kgm2": [0.0, 0.01, 0.0, 0.0]}),
    ("backlash", {"half_gap_rad": [0.0, 0.01, 0.0, 0.0], "rotor_inertia_kgm2": [0.0, 0.01, 0.0, 0.0]}),
])
def test_a_written_transmission_model_loads_and_steps_stably(name, values, tmp_path):
    """to_mjcf: the rotor body keeps its mass in the file, and the written timestep resolves the resonance (the
    model steps 1 s at its own timestep without MuJoCo's instability warning)."""
    import mujoco

    _, model = _model(name, **values)
    path = model.to_mjcf(tmp_path / "m.xml")
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    warned = []
    old = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(warned.append)
    try:
        mujoco.mj_step(m, d, int(1.0 / m.opt.timestep))
    finally:
        mujoco.set_mju_user_warning(old)
    assert not warned and np.all(np.isfinite(d.qpos))


def test_libm_helpers_match_the_c_library_and_broadcast():
    import math

    from huminitive_env.friction import libm_exp, libm_pow

    x = np.array([-0.3, -2.0, 0.0])
    assert list(libm_exp(x.copy())) == [math.exp(v) for v in x]
    np.testing.assert_array_equal(libm_pow(np.array([0.5, 2.0, 3.0]), 0.7), [math.pow(v, 0.7) for v in (0.5, 2, 3)])
    assert libm_pow(2.0, 3.0).shape == () and float(libm_pow(2.0, 3.0)) == 8.0
    assert np.isnan(libm_pow(-1.0, 0.5))            # no real value: NaN, as numpy
    with pytest.raises(ValueError):
        libm_pow(np.ones(3), np.ones(2))              # shapes that do not broadcast are an error, not truncated
    with pytest.raises(TypeError):
        libm_exp(np.array([1, 2]))
