"""An identified model file (huminitive-id fit --out) loads into Huminitive-PickPlace-v0.

Each effect is checked against an independent expectation: the added mass against the
compiled model's subtree masses, the actuator lag against the first-order step response,
the sensor offset against where the PID must then hold the arm.
"""

import gymnasium as gym
import numpy as np
import pytest

import huminitive_env  # noqa: F401
from huminitive_env.arm import ARM_JOINT_NAMES
from huminitive_env.identified_physics import IdentifiedPhysics
from huminitive_env.identify.model import Model
from huminitive_env.pickplace_sim import PickPlaceSim


def _save(tmp_path, model, name="identified.json"):
    path = tmp_path / name
    model.save(path)
    return str(path)


def test_identified_friction_is_used(tmp_path):
    path = _save(tmp_path, Model().add("coulomb", torque_nm=0.3))
    env = gym.make("Huminitive-PickPlace-v0", identified_model=path).unwrapped
    for j in env.sim.arm.joint_names:
        assert env.sim.arm.params.friction_for(j).coulomb_torque_nm == pytest.approx(0.3)
        assert env.sim.arm.friction._tc[env.sim.arm.joint_names.index(j)] == pytest.approx(0.3)
    assert env.sim.compiled == PickPlaceSim().compiled  # friction only: the compiled kernel stays
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()


def test_identified_payload_adds_its_mass_at_the_tool(tmp_path):
    path = _save(tmp_path, Model().add("payload", mass_kg=0.2))
    plain = PickPlaceSim()
    sim = PickPlaceSim(identified=IdentifiedPhysics(path, ARM_JOINT_NAMES))
    # every arm joint now carries 0.2 kg more (subtree masses of the compiled scene), 1e-9 kg
    for j in ARM_JOINT_NAMES:
        b = sim.model.jnt_bodyid[sim.model.joint(j).id]
        assert sim.model.body_subtreemass[b] - plain.model.body_subtreemass[b] == pytest.approx(0.2, abs=1e-9)


def test_identified_lag_filters_the_command_like_a_first_order_system(tmp_path):
    tau_s = 0.05
    path = _save(tmp_path, Model().add("lag", joints=["elbow"], time_constant_s=tau_s))
    sim = PickPlaceSim(identified=IdentifiedPhysics(path, ARM_JOINT_NAMES))
    assert not sim.compiled  # per-step actuator effect: Python substep path
    sim.reset()
    sim.use_pid = False
    e = ARM_JOINT_NAMES.index("elbow")
    cmd = np.zeros(4)
    cmd[e] = 2.0
    n = int(round(tau_s / sim.arm.dt))
    applied = []
    for _ in range(3 * n):
        sim.set_torque_command(cmd)
        sim.substep()
        applied.append(sim.data.ctrl[sim.arm.actuators[e]])
    t = sim.arm.dt * np.arange(1, 3 * n + 1)
    # continuous first-order response 2 (1 - exp(-t/T)); backward Euler at 2 ms is within 0.02 N m
    assert np.max(np.abs(np.array(applied) - 2.0 * (1 - np.exp(-t / tau_s)))) < 0.02
    # the other joints' commands pass unchanged
    assert sim.data.ctrl[sim.arm.actuators[0]] == 0.0


def test_identified_sensor_offset_shifts_where_the_pid_holds_the_arm(tmp_path):
    off = 0.05
    damped = dict(coeff_nms_per_rad=2.0)  # the env's viscous friction, so that the paper's slow PID settles
    paths = [_save(tmp_path, Model().add("viscous", **damped), "plain.json"),
             _save(tmp_path, Model().add("viscous", **damped).add("sensor_offset", joints=["shoulder"], offset_rad=off))]
    sims = {k: PickPlaceSim(identified=IdentifiedPhysics(paths[k], ARM_JOINT_NAMES)) for k in (0, 1)}
    q = {}
    for k, sim in sims.items():
        sim.reset()
        sim.step(2000)  # 4 s: the PID settles on its (measured) target
        q[k] = sim.arm.qpos()
    s = ARM_JOINT_NAMES.index("shoulder")
    # the PID brings the *measured* angle to the target, so the true angle ends `off` lower
    # (measured -0.0508 rad: the gravity torque at the shifted pose differs a little; 3 mrad)
    assert q[1][s] - q[0][s] == pytest.approx(-off, abs=0.003)


def test_env_with_per_step_effects_is_deterministic(tmp_path):
    path = _save(tmp_path, Model().add("lag", time_constant_s=0.02).add("sensor_offset", offset_rad=0.01))
    runs = []
    for _ in range(2):
        env = gym.make("Huminitive-PickPlace-v0", identified_model=path)
        obs, _ = env.reset(seed=3)
        env.action_space.seed(3)
        traj = [obs]
        for _ in range(30):
            traj.append(env.step(env.action_space.sample())[0])
        env.close()
        runs.append(np.array(traj))
    assert np.array_equal(runs[0], runs[1])
    assert np.all(np.isfinite(runs[0]))


def test_transmission_effects_are_refused_with_a_clear_error(tmp_path):
    path = _save(tmp_path, Model().add("backlash", joints=["elbow"], half_gap_rad=0.01, rotor_inertia_kgm2=0.01))
    with pytest.raises(ValueError, match="rotor joint"):
        gym.make("Huminitive-PickPlace-v0", identified_model=path)


def test_identified_model_and_arm_params_are_exclusive(tmp_path):
    from huminitive_env.params import ArmParams

    path = _save(tmp_path, Model().add("coulomb", torque_nm=0.3), "m.json")
    with pytest.raises(ValueError, match="either"):
        gym.make("Huminitive-PickPlace-v0", identified_model=path, arm_params=ArmParams())


def test_identified_load_friction_bound_follows_the_joint_reaction_force(tmp_path):
    from huminitive_env.friction import joint_reaction_force_n

    mu_r = 0.01
    path = _save(tmp_path, Model().add("load_friction", mu_r_m=mu_r))
    sim = PickPlaceSim(identified=IdentifiedPhysics(path, ARM_JOINT_NAMES))
    sim.reset()
    sim.step(50)
    m, d = sim.model, sim.data
    jids = [m.joint(j).id for j in ARM_JOINT_NAMES]
    force = joint_reaction_force_n(m, d, jids)  # the load of the last evaluated state
    sim.substep()
    # the model has no constant friction, so the whole bound is mu r |F| (the hook's one-step-lagged load)
    assert m.dof_frictionloss[sim.arm.dofs] == pytest.approx(mu_r * force, rel=1e-12)
    assert force[1] > 5.0  # the shoulder carries the arm's weight: the check is not trivially 0 == 0


def test_env_with_actuator_effects_pickles_exactly(tmp_path):
    import pickle

    path = _save(tmp_path, Model().add("lag", time_constant_s=0.05))
    env = gym.make("Huminitive-PickPlace-v0", identified_model=path).unwrapped
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (20, 5)).astype(np.float32)
    for a in acts[:10]:
        env.step(a)
    twin = pickle.loads(pickle.dumps(env))
    for a in acts[10:]:
        o1 = env.step(a)[0]
        o2 = twin.step(a)[0]
        assert np.array_equal(o1, o2)  # the lag's internal state travelled with the pickle


@pytest.mark.parametrize("joints", [["wrist", "elbow", "shoulder", "yaw"], ["elbow", "wrist"]])
def test_effects_act_on_their_named_joints_whatever_the_model_joint_order(tmp_path, joints):
    """A fitted model follows the measurement's columns: its joints may be reordered or a subset."""
    model = Model(joints=joints).add("sensor_offset", joints=["wrist"], offset_rad=0.1) \
        .add("lag", joints=["wrist"], time_constant_s=0.05)
    idp = IdentifiedPhysics(_save(tmp_path, model), ARM_JOINT_NAMES)
    sim = PickPlaceSim(identified=idp)
    sim.reset()
    w = ARM_JOINT_NAMES.index("wrist")
    q = np.array([0.1, 0.2, 0.3, 0.4])
    expect = q.copy()
    expect[w] += 0.1
    assert np.array_equal(idp.sensed(q), expect)  # only the wrist reads offset
    u = np.array([1.0, 2.0, 3.0, 4.0])
    a = idp.actuate(u)
    a_dt = sim.arm.dt / (0.05 + sim.arm.dt)  # backward-Euler lag from rest: one step of the filter
    assert np.array_equal(np.delete(a, w), np.delete(u, w))  # the other joints pass unchanged
    assert a[w] == pytest.approx(a_dt * u[w], rel=1e-12)


def test_identified_model_refuses_the_load_friction_keyword(tmp_path):
    path = _save(tmp_path, Model().add("coulomb", torque_nm=0.3))
    with pytest.raises(ValueError, match="load_friction effect"):
        gym.make("Huminitive-PickPlace-v0", identified_model=path, joint_friction_model="load")
