"""Hidden-effect proof of ``load_friction`` (load-dependent pin friction, the paper's tribometer law)
and the agreement of its two hooks with the environment's PinJointFriction.

Proof, as for the library effects (tests/test_identify_effects.py, same data: 8 s at 500 Hz,
built-in arm, seed 1, default noise): with ``load_friction`` hidden,

1. ``diagnose`` ranks it first and accepts it -- ahead of plain ``coulomb``, the same law at
   constant load. make-data's Fourier excitation varies the transmitted force by 7 % (yaw,
   shoulder) to 22 % (wrist) RMS through the links' accelerations, which is what separates them;
2. after adding it and refitting, the held-out residual is at most 1.2 x the true model's
   (+1e-4 N m) on every joint (the noise floor);
3. the fitted ``mu r`` is within 5 % of the truth on every joint.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from huminitive_env.arm import ARM_JOINT_NAMES, ArmSim
from huminitive_env.identify import EFFECTS, Model, diagnose, fit, make_data
from huminitive_env.identify.effects_load import LoadFriction, reaction_forces_along
from huminitive_env.params import ArmParams, PinJointFriction

from test_identify_effects import FLOOR_FACTOR, heldout_rms

DUR = 8.0
MU_R_REL_TOL = 0.05


def test_registered_with_signature():
    cls = EFFECTS["load_friction"]
    assert cls is LoadFriction and cls.kind == "friction"
    assert "|F_joint" in cls.signature and "Coulomb" in cls.signature
    assert [p.name for p in cls.params] == ["mu_r_m"] and cls.params[0].unit == "m"


def test_sim_hook_is_the_env_pin_law():
    """friction_bound of the effect = the load term of ArmSim's PinJointFriction on the same state."""
    mu, r = 0.1, 0.006
    sim = ArmSim(params=ArmParams.uniform(ARM_JOINT_NAMES, PinJointFriction(
        friction_coeff=mu, pin_radius_m=r, stribeck_torque_nm=0.0, viscous_coeff_nms_per_rad=0.0)), compiled=False)
    sim.reset(qpos=[0.3, 1.2, -0.7, -1.0], qvel=[0.5, -1.0, 2.0, 1.5])
    model = Model()
    eff = LoadFriction(mu_r_m=mu * r).bind(model.ctx.joints)
    extra = eff.friction_bound(sim.model, sim.data, model.ctx, eff.values)
    sim.friction.update(sim.data)
    np.testing.assert_allclose(extra, sim.model.dof_frictionloss[sim.dofs], rtol=1e-14)


def test_residual_forces_are_statics_at_rest():
    """Inverse dynamics at rest gives each joint's subtree weight (the residual's |F| reference)."""
    model = Model()
    ctx = model.ctx
    m = ctx.load_spec().compile()
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    q = np.tile(ctx.home, (3, 1)) + np.array([[0.0, 0, 0, 0], [0.3, -0.2, 0.4, 0.1], [-0.5, 0.3, -0.6, 0.8]])
    F = reaction_forces_along(m, ctx.qadr, ctx.dofs, ctx.jids, ctx.home_full, q, 0 * q, 0 * q)
    weight = m.body_subtreemass[m.jnt_bodyid[ctx.jids]] * -m.opt.gravity[2]
    np.testing.assert_allclose(F, np.tile(weight, (3, 1)), rtol=1e-9)


def test_hidden_load_friction_found_refit_and_recovered():
    nominal = Model()
    meas, answer, truth = make_data("load_friction", seed=1, duration_s=DUR, nominal=nominal)

    d = diagnose(meas, nominal)
    names = [c.effect for c in d.candidates]
    top = d.candidates[0]
    assert d.missing_effect_found, d.message
    assert top.effect == "load_friction" and top.action == "add" and top.accepted, names[:3]
    assert names.index("load_friction") < names.index("coulomb")

    out = fit(meas, nominal, ["load_friction"])
    floor = heldout_rms(truth, meas)
    got = heldout_rms(out.model, meas)
    assert np.all(got <= FLOOR_FACTOR * floor + 1e-4), (got, floor)

    a = out.model.get("load_friction").values["mu_r_m"]
    b = truth.get("load_friction").values["mu_r_m"]
    np.testing.assert_allclose(a, b, rtol=MU_R_REL_TOL)


def test_load_friction_refuses_slide_joints():
    """mu r |F| is a torque: on the grasp rig's slide joints the effect is refused (diagnose skips it)."""
    from huminitive_env.identify.effects_load import LoadFriction
    from huminitive_env.identify.grasp_rig import grasp_rig_model

    rig = grasp_rig_model("none")
    assert LoadFriction.default_joints(rig.ctx) == []
    with pytest.raises(ValueError, match="needs hinge joints"):
        make_data("load_friction", seed=0, duration_s=1.0, nominal=rig)
