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
from huminitive_env.fast_step import kernel_available, kernel_unavailable_reason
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
    assert sim.compiled == kernel_available()  # a lag runs in the compiled kernel (when built)
    sim.reset()
    sim.use_pid = False
    e = ARM_JOINT_NAMES.index("elbow")
    cmd = np.zeros(4)
    cmd[e] = 2.0
    n = int(round(tau_s / sim.arm.dt))
    applied = []
    for _ in range(3 * n):
        sim.set_torque_command(cmd)
        sim.step(1)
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
    assert env.sim.compiled == kernel_available()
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


# ---------------------------------------------------------------- per-step effects in the compiled kernel
needs_kernel = pytest.mark.skipif(not kernel_available(), reason=f"kernel not built: {kernel_unavailable_reason()}")

_KERNEL_MODELS = {
    # offsets into the PID, then the chain lag -> saturation (saturation active: limits below the commands)
    "offset_lag_saturation": lambda: Model().add("sensor_offset", offset_rad=[0.02, -0.03, 0.04, 0.01])
    .add("lag", time_constant_s=[0.02, 0.01, 0.03, 0.005]).add("saturation", limit_nm=[3.0, 6.0, 1.5, 0.3]),
    # reordered subset of joints, saturation before lag (chain order is the model's), fractional delay
    "subset_saturation_lag_delay": lambda: Model(joints=["wrist", "elbow", "shoulder"])
    .add("saturation", joints=["elbow", "wrist"], limit_nm=1.0)
    .add("lag", joints=["wrist", "shoulder"], time_constant_s=0.02)
    .add("delay", delay_s=0.005).add("sensor_offset", joints=["wrist"], offset_rad=0.1),
}


def _rollout(env, n_steps, seed=2):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    rows = [np.concatenate([obs, env.data.qpos, env.data.ctrl])]
    for _ in range(n_steps):
        obs, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 5).astype(np.float32))
        rows.append(np.concatenate([obs, env.data.qpos, env.data.ctrl, [env.sim.work_j]]))
        if term or trunc:
            rows.append(np.concatenate([env.reset()[0], env.data.qpos, env.data.ctrl, [env.sim.work_j]]))
    return rows


@needs_kernel
@pytest.mark.parametrize("control_mode", ["joint_delta", "torque"])
@pytest.mark.parametrize("model", sorted(_KERNEL_MODELS))
def test_kernel_runs_identified_effects_bit_identical_to_the_python_path(tmp_path, model, control_mode):
    """The compiled kernel's sensor offset, lag, saturation and delay are the Python path's, bit for bit."""
    path = _save(tmp_path, _KERNEL_MODELS[model]())
    envs = [gym.make("Huminitive-PickPlace-v0", identified_model=path, control_mode=control_mode).unwrapped
            for _ in range(2)]
    assert envs[0].sim.compiled and envs[0].sim.identified.kernel_runs_per_step
    envs[1].sim._kernel = None  # Python substeps (IdentifiedPhysics.sensed / .actuate)
    runs = [_rollout(env, 300) for env in envs]
    assert len(runs[0]) == len(runs[1])
    for a, b in zip(*runs):
        assert np.array_equal(a, b)
    # the saturation acts: no joint torque beyond its limit L (a lag or delay after it only averages
    # clipped values); where it ends the chain, random torque commands (up to the motor limit) reach L
    sim = envs[0].sim
    lo = len(envs[0]._obs_buf) + sim.model.nq
    ctrl = np.array([r[lo:lo + sim.model.nu] for r in runs[0]])[:, sim.arm.actuators]
    for e in sim.identified.effects:
        if e.name == "saturation":
            cols = [ARM_JOINT_NAMES.index(j) for j in e.joints]
            peak = np.max(np.abs(ctrl[:, cols]), axis=0)
            assert np.all(peak <= e.values["limit_nm"])
            if control_mode == "torque" and e is sim.identified.actuators[-1]:
                assert np.array_equal(peak, e.values["limit_nm"])
    for env in envs:
        env.close()


@needs_kernel
def test_env_with_kernel_effects_pickles_exactly_across_reset(tmp_path):
    """The kernel's lag and delay states live in the identified model's arrays: pickling and reset
    restore them in place, so the twin continues bit for bit."""
    import pickle

    path = _save(tmp_path, _KERNEL_MODELS["subset_saturation_lag_delay"]())
    env = gym.make("Huminitive-PickPlace-v0", identified_model=path, control_mode="torque").unwrapped
    assert env.sim.compiled
    rng = np.random.default_rng(4)
    acts = rng.uniform(-1, 1, (40, 5)).astype(np.float32)
    env.reset(seed=1)
    for a in acts[:10]:
        env.step(a)
    env.reset(seed=5)  # the states are re-initialised in place
    for a in acts[10:20]:
        env.step(a)
    twin = pickle.loads(pickle.dumps(env))
    assert twin.sim.compiled
    for a in acts[20:]:
        assert np.array_equal(env.step(a)[0], twin.step(a)[0])
        assert np.array_equal(env.data.ctrl, twin.data.ctrl)


def test_other_per_step_effects_keep_the_python_path(tmp_path):
    path = _save(tmp_path, Model().add("lag", time_constant_s=0.02).add("load_friction", mu_r_m=0.01))
    idp = IdentifiedPhysics(path, ARM_JOINT_NAMES)
    assert idp.per_step and not idp.kernel_runs_per_step  # friction_bound: Python substeps only
    assert not PickPlaceSim(identified=idp).compiled
    with pytest.raises(ValueError, match="only the Python substep path"):
        PickPlaceSim(identified=IdentifiedPhysics(path, ARM_JOINT_NAMES), compiled=True)
