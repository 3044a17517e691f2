"""Load-dependent joint friction (PinJointFriction) and the wear law (FrictionWear).

References used here, independent of the code under test:

* statics: at rest, the force a joint transmits is the weight of everything beyond it,
  ``subtree mass x g`` (so doubling a payload m_p adds ``m_p g`` at every joint carrying it);
* Table 4 with Al6061 (2700 kg/m^3) for the default pin radii;
* the wear law's closed form and the paper's "stabilised in 200-300 s" (Fig. 15);
* a hand-written loop of the constant-parameter route (``dof_frictionloss = tau_c + (tau_brk -
  tau_c) exp(-c_tr |qd|)`` then ``mj_step``), which must reproduce ArmSim bit for bit.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from huminitive_env.arm import ARM_JOINT_NAMES, ArmSim
from huminitive_env.assets_path import arm_scene_xml
from huminitive_env.fast_step import kernel_available, kernel_unavailable_reason
from huminitive_env.friction import JointFrictionApplier, pin_radius_from_geometry
from huminitive_env.params import (
    ENV_JOINT_FRICTION,
    PIN_FRICTION_COEFF_RANGE,
    ArmParams,
    FrictionWear,
    JointFriction,
    PinJointFriction,
)
from huminitive_env.pickplace_sim import PickPlaceSim

needs_kernel = pytest.mark.skipif(not kernel_available(), reason=f"kernel not built: {kernel_unavailable_reason()}")

STATICS_RTOL = 1e-6
"""At an exactly gravity-compensated pose the arm does not move: |F| = subtree weight to rounding."""
G = 9.81
POSE = np.array([0.4, 1.1, -0.9, -1.3])


def _payload_model(mass_kg: float) -> mujoco.MjModel:
    """The arm scene with a point payload at the tool point (a collision-free sphere on the hand)."""
    spec = mujoco.MjSpec.from_file(str(arm_scene_xml()))
    spec.body("hand").add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.005, 0, 0], pos=[0.170, 0, 0],
                               mass=mass_kg, contype=0, conaffinity=0)
    return spec.compile()


def _held_at_pose(model, params, compiled=False, n=50):
    """Arm at POSE, motors holding exactly the gravity torque; returns the sim after ``n`` steps."""
    sim = ArmSim(params=params, model=model, compiled=compiled)
    sim.reset(qpos=POSE)
    hold = sim.data.qfrc_bias[sim.dofs].copy()  # at rest qfrc_bias is the gravity torque
    sim.step(hold, n_substeps=n)
    return sim


def test_default_pin_radii_follow_table4_geometry():
    """Half the thinner adjoining link's radius, links as Table 4 Al6061 cylinders r = sqrt(m/(rho pi L))."""
    table4 = {"upper_arm": (0.14, 0.118), "lower_arm": (0.947, 0.249), "forearm": (0.257, 0.423),
              "hand": (0.395, 0.170)}
    r = {k: math.sqrt(m / (2700.0 * math.pi * L)) for k, (m, L) in table4.items()}
    expected = [0.5 * r["upper_arm"], 0.5 * min(r["upper_arm"], r["lower_arm"]),
                0.5 * min(r["lower_arm"], r["forearm"]), 0.5 * min(r["forearm"], r["hand"])]
    sim = ArmSim(params=ArmParams.uniform(ARM_JOINT_NAMES, PinJointFriction()), compiled=False)
    np.testing.assert_allclose(sim.friction.pin_radius_m, expected, rtol=1e-3)  # MJCF radii: 5 digits
    # an explicit radius wins over the geometry
    sim2 = ArmSim(params=ArmParams.uniform(ARM_JOINT_NAMES, PinJointFriction(pin_radius_m=0.01)), compiled=False)
    assert np.all(sim2.friction.pin_radius_m == 0.01)


def test_default_mu_is_in_the_measured_range():
    lo, hi = PIN_FRICTION_COEFF_RANGE
    assert (lo, hi) == (0.08, 0.11)  # paper section 4.2
    assert lo <= PinJointFriction().friction_coeff <= hi


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=needs_kernel)])
def test_doubling_payload_raises_coulomb_by_mu_r_delta_force(compiled):
    """Doubling a 0.3 kg payload raises every joint's bound by mu r delta|F|: delta|F| from the
    simulation's reaction forces and, independently, m_p g from statics."""
    mp = 0.3
    params = ArmParams.uniform(ARM_JOINT_NAMES, PinJointFriction.from_joint_friction(ENV_JOINT_FRICTION))
    a = _held_at_pose(_payload_model(mp), params, compiled)
    b = _held_at_pose(_payload_model(2 * mp), params, compiled)
    for s in (a, b):
        assert np.abs(s.qvel()).max() < 1e-9  # held: truly at rest
    fa, fb = a.friction.reaction_force_n, b.friction.reaction_force_n
    mur = a.friction.coulomb_coeff_m
    bound_a = a.model.dof_frictionloss[a.dofs]
    bound_b = b.model.dof_frictionloss[b.dofs]
    # (1) against the reaction forces the simulation reports
    np.testing.assert_allclose(bound_b - bound_a, mur * (fb - fa), rtol=0, atol=1e-12)
    # (2) against statics: |F_j| = subtree mass x g; the payload adds m_p g at all four joints
    for s, f in ((a, fa), (b, fb)):
        weight = s.model.body_subtreemass[s.model.jnt_bodyid[s.friction.joint_ids]] * -s.model.opt.gravity[2]
        np.testing.assert_allclose(f, weight, rtol=STATICS_RTOL)
    np.testing.assert_allclose(bound_b - bound_a, mur * mp * G, rtol=STATICS_RTOL)
    # the load term is the Coulomb torque mu r |F|; the rest of the bound is the unchanged Stribeck part
    np.testing.assert_allclose(bound_a - a.friction.load_coulomb_torque_nm(),
                               ENV_JOINT_FRICTION.breakaway_torque_nm - ENV_JOINT_FRICTION.coulomb_torque_nm,
                               rtol=1e-9)


def _yaw_only_pin():
    """Pin friction (no Stribeck, no viscous) on yaw; the other joints keep Table 3 (25 N m holds them)."""
    pin = PinJointFriction(stribeck_torque_nm=0.0, viscous_coeff_nms_per_rad=0.0)
    return ArmParams(friction={"yaw": pin})


def test_stick_below_and_slip_above_the_load_bound():
    sim = ArmSim(params=_yaw_only_pin(), compiled=False)
    m = sim.model
    yaw_body = m.jnt_bodyid[sim.friction.joint_ids[0]]
    bound_static = sim.friction.coulomb_coeff_m[0] * m.body_subtreemass[yaw_body] * G  # statics: mu r M g

    # stick: 80 % of the bound for 1 s -> the yaw joint stays put
    sim.reset()
    q0 = sim.qpos()[0]
    w_max = 0.0
    for _ in range(500):
        sim.step([0.8 * bound_static, 0, 0, 0])
        w_max = max(w_max, abs(sim.qvel()[0]))
    assert w_max < 1e-4 and abs(sim.qpos()[0] - q0) < 1e-4, (w_max, sim.qpos()[0] - q0)

    # slip: 200 % -> it slides, opposed by exactly the bound mu r |F| (|F| = weight + small centripetal load)
    sim.reset()
    for _ in range(500):
        sim.step([2.0 * bound_static, 0, 0, 0])
    w = sim.qvel()[0]
    assert w > 0.01
    tau_f = sim.friction_torques()[0]
    bound_now = sim.friction.load_coulomb_torque_nm()[0]
    assert tau_f == pytest.approx(-bound_now, rel=1e-6)
    assert bound_now == pytest.approx(bound_static, rel=0.05)
    # and the motion follows: acceleration (tau - bound) / I over the last steps, within 5 %
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, sim.data, M)
    w0 = sim.qvel()[0]
    sim.step([2.0 * bound_static, 0, 0, 0], n_substeps=50)
    acc = (sim.qvel()[0] - w0) / (50 * sim.dt)
    assert acc == pytest.approx((2.0 * bound_static - bound_static) / M[0, 0], rel=0.05)


def test_constant_route_is_the_hand_written_loop_bit_for_bit():
    """The constant-parameter model keeps exactly its route: no load term, no rnePostConstraint."""
    jf = [JointFriction(), ENV_JOINT_FRICTION, JointFriction(0.7, 0.6, 1.0), ENV_JOINT_FRICTION]
    params = ArmParams(friction=dict(zip(ARM_JOINT_NAMES, jf)))
    runs = []
    for path in ("ref", "py", "c") if kernel_available() else ("ref", "py"):
        sim = ArmSim(params=params, compiled=(path == "c"))
        m, d = sim.model, sim.data
        tc = np.array([p.coulomb_torque_nm for p in jf])
        dt = np.array([p.breakaway_torque_nm - p.coulomb_torque_nm for p in jf])
        ct = np.array([p.transition_coeff_s_per_rad for p in jf])
        rng = np.random.default_rng(5)
        traj = []
        for _ in range(100):
            tau = rng.uniform(-30, 30, 4)
            if path == "ref":
                d.ctrl[sim.actuators] = tau
                for _ in range(5):
                    m.dof_frictionloss[sim.dofs] = tc + dt * np.exp(-ct * np.abs(d.qvel[sim.dofs]))
                    mujoco.mj_step(m, d)
            else:
                sim.step(tau, n_substeps=5)
            traj.append(np.concatenate([d.qpos, d.qvel]))
        runs.append(np.array(traj))
    for r in runs[1:]:
        assert np.array_equal(runs[0], r)


def test_load_route_at_zero_mu_equals_constant_route_bit_for_bit():
    """mu = 0 leaves only the Stribeck part: the same trajectory as a constant model with tau_c = 0,
    so the per-step mj_rnePostConstraint has no side effect on the dynamics."""
    out = []
    pin = PinJointFriction(friction_coeff=0.0)
    for fr in (pin, JointFriction(breakaway_torque_nm=pin.stribeck_torque_nm, coulomb_torque_nm=0.0,
                                  viscous_coeff_nms_per_rad=pin.viscous_coeff_nms_per_rad)):
        sim = ArmSim(params=ArmParams.uniform(ARM_JOINT_NAMES, fr), compiled=False)
        assert sim.friction.load_dependent == isinstance(fr, PinJointFriction)
        rng = np.random.default_rng(2)
        traj = []
        for _ in range(100):
            sim.step(rng.uniform(-5, 5, 4), n_substeps=5)
            traj.append(np.concatenate([sim.data.qpos, sim.data.qvel]))
        out.append(np.array(traj))
    assert np.array_equal(out[0], out[1])


@needs_kernel
def test_kernel_equals_python_with_load_model_and_wear():
    wear = FrictionWear(run_in_factor=1.6, wear_per_hour=500.0)  # fast, so the factor changes visibly
    params = ArmParams.uniform(ARM_JOINT_NAMES, PinJointFriction.from_joint_friction(ENV_JOINT_FRICTION))
    runs = []
    for compiled in (False, True):
        sim = PickPlaceSim(objects=("egg",), arm_params=params, compiled=compiled, friction_wear=wear)
        sim.reset()
        sim.place_object("egg", [0.44, 0.0], 0.3)
        rng = np.random.default_rng(7)
        traj = []
        for _ in range(150):
            sim.q_target = sim.q_target + rng.uniform(-0.02, 0.02, 4)
            sim.gripper.set_grip(sim.data, rng.uniform(-2, 5))
            sim.step(10)
            traj.append(np.concatenate([sim.data.qpos, sim.data.qvel, sim.data.ctrl,
                                        sim.model.dof_frictionloss[sim.arm.dofs], sim.arm.friction.reaction_force_n,
                                        [sim.operating_time_s, sim.arm.wear_factor]]))
        runs.append((np.array(traj), sim.work_j, vars(sim.state).copy()))
    (a, wa, sa), (b, wb, sb) = runs
    assert np.array_equal(a, b) and wa == wb and sa == sb
    # the factor in effect over each control step is the law at the step's start
    dt = 10 * sim.arm.dt
    np.testing.assert_allclose(a[:, -1], [wear.factor(t - dt) for t in a[:, -2]], rtol=1e-12)
    assert a[-1, -1] != a[0, -1]


@needs_kernel
def test_arm_kernel_equals_python_with_load_model():
    params = ArmParams(friction={"yaw": PinJointFriction(), "elbow": PinJointFriction(pin_radius_m=0.02)})
    out = []
    for compiled in (False, True):
        sim = ArmSim(params=params, compiled=compiled)
        rng = np.random.default_rng(3)
        traj = []
        for _ in range(200):
            sim.step(rng.uniform(-40, 40, 4), n_substeps=5)
            traj.append(np.concatenate([sim.data.qpos, sim.data.qvel, sim.friction.reaction_force_n]))
        out.append(np.array(traj))
    assert np.array_equal(out[0], out[1])


def test_wear_law_closed_form():
    w = FrictionWear(run_in_factor=1.4, wear_per_hour=0.5)
    for t in (0.0, 30.0, 83.3, 250.0, 600.0, 3600.0, 7200.0):
        expected = 1.0 + 0.4 * math.exp(-t / (250.0 / 3.0)) + 0.5 * t / 3600.0
        assert w.factor(t) == pytest.approx(expected, rel=1e-14)
    # the default time constant puts the run-in within 5 % of its excess at 250 s (Fig. 15: 200-300 s)
    r = FrictionWear(run_in_factor=2.0)
    assert (r.factor(250.0) - 1.0) == pytest.approx(math.exp(-3.0), rel=1e-12)
    assert (r.factor(200.0) - 1.0) > 0.05 > (r.factor(300.0) - 1.0)
    assert FrictionWear(wear_per_hour=0.5).time_for_factor(3.0) == pytest.approx(4 * 3600.0)


def test_wear_scales_the_coulomb_part_only_and_ages_across_episodes():
    import gymnasium as gym

    import huminitive_env  # noqa: F401

    wear = FrictionWear(run_in_factor=1.5, wear_per_hour=100.0)
    for model in ("constant", "load"):
        env = gym.make("Huminitive-PickPlace-v0", joint_friction_model=model, friction_wear=wear,
                       operating_time_s=10.0).unwrapped
        _, info = env.reset(seed=0)
        assert info["operating_time"] == 10.0
        n_steps = 0
        for episode in range(2):
            for _ in range(20):
                _, _, _, _, info = env.step(np.zeros(5, np.float32))
                n_steps += 1
            t_last_start = info["operating_time"] - env.frame_skip * env.sim.arm.dt
            assert info["friction_wear_factor"] == pytest.approx(wear.factor(t_last_start), rel=1e-12)
            _, info = env.reset()
            assert info["operating_time"] == pytest.approx(10.0 + n_steps * env.dt, rel=1e-12)  # not cleared
        fr = env.sim.arm.friction
        f = fr.wear_factor
        if model == "constant":
            np.testing.assert_allclose(fr._tc, ENV_JOINT_FRICTION.coulomb_torque_nm * f, rtol=1e-15)
        else:
            np.testing.assert_allclose(fr._mur, PinJointFriction().friction_coeff * fr.pin_radius_m * f, rtol=1e-15)
        # Stribeck and viscous parts unchanged
        np.testing.assert_array_equal(fr._dtau, ENV_JOINT_FRICTION.breakaway_torque_nm
                                      - ENV_JOINT_FRICTION.coulomb_torque_nm)
        np.testing.assert_array_equal(env.sim.model.dof_damping[fr.dofs], ENV_JOINT_FRICTION.viscous_coeff_nms_per_rad)
        env.close()


def test_env_default_is_unchanged_constant_model():
    import gymnasium as gym

    import huminitive_env  # noqa: F401

    env = gym.make("Huminitive-PickPlace-v0").unwrapped
    _, info = env.reset(seed=0)
    fr = env.sim.arm.friction
    assert not fr.load_dependent and env.sim.arm.wear is None
    assert "operating_time" not in info and "friction_wear_factor" not in info  # info as before
    assert all(p == ENV_JOINT_FRICTION for p in fr.params)
    env.close()


@pytest.mark.parametrize("kwargs, match", [
    (dict(friction_coeff=-0.1), "friction_coeff"),
    (dict(friction_coeff=1.5), "friction_coeff"),
    (dict(friction_coeff=float("nan")), "friction_coeff"),
    (dict(friction_coeff="0.1"), "friction_coeff"),
    (dict(pin_radius_m=0.0), "pin_radius_m"),
    (dict(pin_radius_m=-0.004), "pin_radius_m"),
    (dict(pin_radius_m=0.5), "pin_radius_m"),
    (dict(pin_radius_m=float("inf")), "pin_radius_m"),
    (dict(stribeck_torque_nm=-1.0), "stribeck_torque_nm"),
    (dict(viscous_coeff_nms_per_rad=-1.0), "viscous_coeff_nms_per_rad"),
    (dict(linear_threshold_rad_s=0.0), "linear_threshold_rad_s"),
])
def test_bad_pin_parameters_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PinJointFriction(**kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(run_in_factor=0.0), "run_in_factor"),
    (dict(run_in_factor=float("nan")), "run_in_factor"),
    (dict(run_in_time_constant_s=0.0), "run_in_time_constant_s"),
    (dict(run_in_time_constant_s=-5.0), "run_in_time_constant_s"),
    (dict(wear_per_hour=float("inf")), "wear_per_hour"),
    (dict(wear_per_hour="fast"), "wear_per_hour"),
])
def test_bad_wear_parameters_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FrictionWear(**kwargs)


@pytest.mark.filterwarnings("ignore:joints .* keep MuJoCo's default dry-friction softness")
def test_bad_uses_refused():
    import gymnasium as gym

    import huminitive_env  # noqa: F401

    with pytest.raises(ValueError, match="operating time"):
        FrictionWear().factor(-1.0)
    with pytest.raises(ValueError, match="wear_per_hour must be >= 0"):
        FrictionWear(wear_per_hour=-1.0)
    with pytest.raises(ValueError, match="JointFriction or a PinJointFriction"):
        ArmParams(friction={"yaw": 0.4})
    with pytest.raises(ValueError, match="must be a number"):
        FrictionWear(run_in_factor=True)
    with pytest.raises(ValueError, match="must be a number"):
        JointFriction(coulomb_torque_nm="0.4")
    # a pin turning in a bush is a hinge: on a slide joint mu r |F| would be a torque on a force joint
    slide = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint name='s' type='slide'/><geom size='0.1' mass='1'/></body></worldbody></mujoco>")
    with pytest.raises(ValueError, match="needs a hinge joint"):
        JointFrictionApplier(slide, ["s"], [PinJointFriction(pin_radius_m=0.005)])
    with pytest.raises(ValueError, match="pass the joint's radius"):
        PinJointFriction().at_load(10.0)
    with pytest.raises(ValueError, match="joint_friction_model"):
        gym.make("Huminitive-PickPlace-v0", joint_friction_model="lugre")
    with pytest.raises(ValueError, match="friction_wear"):
        gym.make("Huminitive-PickPlace-v0", friction_wear=2.0)
    with pytest.raises(ValueError, match="joint_friction_model='load'"):
        gym.make("Huminitive-PickPlace-v0", joint_friction=PinJointFriction())
    with pytest.raises(ValueError, match="wear"):
        ArmSim(wear=0.5, compiled=False)
    with pytest.raises(ValueError, match="operating_time_s"):
        ArmSim(operating_time_s=-1.0, compiled=False)
    # no link geometry to derive a pin radius from: refuse, name the fix
    box = mujoco.MjModel.from_xml_string("""<mujoco><worldbody><body><joint name="j" type="hinge"/>
        <geom type="box" size=".1 .1 .1" mass="1"/></body></worldbody></mujoco>""")
    with pytest.raises(ValueError, match="pin_radius_m"):
        pin_radius_from_geometry(box, 0)
    with pytest.raises(ValueError, match="pin_radius_m"):
        JointFrictionApplier(box, ["j"], [PinJointFriction()])
    JointFrictionApplier(box, ["j"], [PinJointFriction(pin_radius_m=0.005)])  # explicit radius: fine


def test_load_model_with_wear_pickles_exactly():
    """Operating time and the wear factor travel with the pickle (the joints keep their age)."""
    import pickle

    import gymnasium as gym

    import huminitive_env  # noqa: F401

    env = gym.make("Huminitive-PickPlace-v0", joint_friction_model="load",
                   friction_wear=FrictionWear(run_in_factor=2.0, wear_per_hour=0.5), operating_time_s=100.0).unwrapped
    env.reset(seed=2)
    acts = np.random.default_rng(1).uniform(-1, 1, (40, 5)).astype(np.float32)
    for a in acts[:20]:
        env.step(a)
    twin = pickle.loads(pickle.dumps(env))
    for a in acts[20:]:
        o1, _, _, _, i1 = env.step(a)
        o2, _, _, _, i2 = twin.step(a)
        assert np.array_equal(o1, o2)
        assert i1["operating_time"] == i2["operating_time"] and i1["friction_wear_factor"] == i2["friction_wear_factor"]
    assert i1["operating_time"] == pytest.approx(100.0 + 40 * env.dt)
