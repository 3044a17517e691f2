"""In-grasp rotation (paper section 3): the rolling-fingertip gripper and Huminitive-PickRotatePlace-v0.

Physics rig (as tests/test_gripper.py's air rig): the arm held still by Table 3's joint friction,
hand pointing down, the object pinned at the grasp centre while the fingers close, then released
and turned by the rollers. What could fail: the turn rate against rolling without slip at the
measured contact points, the friction threshold of the turn, holding at zero command; then the
environment's contracts (documented spaces, checker, determinism, pickling), v0 untouched, and
the scripted baseline.
"""

from __future__ import annotations

import inspect
import math
import pickle
import re

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import huminitive_env  # noqa: F401  (registers the environments)
from huminitive_env.arm import ARM_JOINT_NAMES
from huminitive_env.baseline_rotate import TURN_ERROR, RotateBaselinePolicy
from huminitive_env.envs.pick_place import OBS_LAYOUT as V0_LAYOUT
from huminitive_env.envs.pick_place import PickPlaceEnv
from huminitive_env.envs.pick_rotate_place import OBS_LAYOUT, REWARD_TERMS, PickRotatePlaceEnv, turn_about_axis
from huminitive_env.kinematics import DHTable
from huminitive_env.params import OBJECTS, ArmParams, FingerParams, JointFriction
from huminitive_env.pickplace_sim import PickPlaceSim
from huminitive_env.scene_builder import build_pickplace_spec

ENV_ID = "Huminitive-PickRotatePlace-v0"
HELD_ARM = ArmParams.uniform(ARM_JOINT_NAMES, friction=JointFriction())
XY = (0.40, 0.0)
ROLL_RATE = 5.0  # roller rate command of the rigs [rad/s]
TORSION_M = 0.005  # torsional friction length of the pivot pad's pair (scene_builder) [m]


# ------------------------------------------------------------------------------ rig
def air_grasp(obj: str, grip_n: float, fingers: FingerParams | None = None, settle_s: float = 0.4) -> PickPlaceSim:
    sim = PickPlaceSim((obj,), arm_params=HELD_ARM, fingers=None if fingers is None else (fingers,) * 3,
                       rolling_fingertips=True)
    m, d = sim.model, sim.data
    dh = DHTable.from_model(m, site="gripper/grasp_center")
    sim.reset(arm_qpos=dh.inverse(np.array([XY[0], XY[1], 0.2]), -math.pi / 2))
    sim.place_object(obj, XY, 0.0)
    qa, va = sim.object_qadr, sim.object_dofadr
    d.qpos[qa:qa + 3] = d.site_xpos[sim.gripper.grasp_site]
    mujoco.mj_forward(m, d)
    pose = d.qpos[qa:qa + 7].copy()
    sim.gripper.set_grip(d, grip_n)
    for _ in range(int(round(settle_s / m.opt.timestep))):
        sim.substep()
        d.qpos[qa:qa + 7] = pose
        d.qvel[va:va + 6] = 0.0
    mujoco.mj_forward(m, d)
    return sim


def spin_about_grasp_axis(sim) -> float:
    """Object angular velocity about the grasp axis [rad/s] (free joint: body-frame angvel)."""
    d, va = sim.data, sim.object_dofadr
    w = d.xmat[sim.object_body].reshape(3, 3) @ d.qvel[va + 3:va + 6]
    return float(w @ sim.gripper.grasp_axis(d))


def rolling_prediction(sim) -> tuple[float, dict]:
    """Object spin [rad/s] if every roller contact rolls without slip: the mean over rollers of
    roller rate * (contact point's distance from the roller axis) / (its distance from the grasp
    axis through the object's centre), from MuJoCo's contact points; also those contacts."""
    m, d = sim.model, sim.data
    g = sim.gripper
    axis = g.grasp_axis(d)
    centre = d.xpos[sim.object_body]
    rates = g.roller_rates(d)
    preds, contacts = [], {}
    for i in range(d.ncon):
        c = d.contact[i]
        names = {m.geom(int(k)).name for k in c.geom}
        for k in (1, 2):
            if f"gripper/roller_{k}" in names:
                b = m.body(f"gripper/roller_{k}").id
                ax = d.xmat[b].reshape(3, 3)[:, 2]  # the hinge axis
                v = c.pos - d.xpos[b]
                r_roller = np.linalg.norm(v - ax * (v @ ax))
                u = c.pos - centre
                r_object = np.linalg.norm(u - axis * (u @ axis))
                preds.append(rates[k - 1] * r_roller / r_object)
                contacts[k] = (r_roller, r_object)
    assert sorted(contacts) == [1, 2], "both rollers must touch the object"
    return float(np.mean(preds)), contacts


def roll(sim, seconds: float, rate: float = ROLL_RATE, window_s: float = 0.3):
    """Command ``rate`` for ``seconds``; mean measured and predicted spin over the last ``window_s``."""
    sim.gripper.set_roll_rate(sim.data, rate)
    n, keep = int(round(seconds / 0.002)), int(round(window_s / 0.002))
    w, p = [], []
    for k in range(n):
        sim.substep()
        if k >= n - keep:
            w.append(spin_about_grasp_axis(sim))
            p.append(rolling_prediction(sim)[0])
    return float(np.mean(w)), float(np.mean(p))


def assert_healthy(sim) -> None:
    d = sim.data
    counts = {mujoco.mjtWarning(i).name: int(d.warning[i].number) for i in range(len(d.warning))}
    assert all(v == 0 for v in counts.values()), counts
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))


# -------------------------------------------------------------------------- physics
ROLL_TOL = 0.02
"""Rolling without slip: measured spin within 2 % of the contact-point prediction (the contact
points move by the indentation over the window; measured: 0.02 % for the tomato)."""


@pytest.mark.parametrize("obj, grip", [("tomato", 1.5), ("egg", 1.0)])
def test_turn_rate_is_rolling_without_slip(obj, grip):
    sim = air_grasp(obj, grip)
    sim.model.opt.gravity[:] = 0.0  # the torque balance alone (the weight is test (c)'s)
    w, pred = roll(sim, 0.4, window_s=0.1)
    assert pred > 0.5  # the rollers turn and touch
    assert w == pytest.approx(pred, rel=ROLL_TOL)
    assert_healthy(sim)


def test_turns_with_its_weight_in_the_grasp():
    sim = air_grasp("tomato", 1.5)
    z0 = sim.data.xpos[sim.object_body][2]
    w, pred = roll(sim, 0.6)
    assert w == pytest.approx(pred, rel=ROLL_TOL)
    assert sim.gripper.pad_normal_forces(sim.data).min() > 1.0  # still held by all three
    assert abs(sim.data.xpos[sim.object_body][2] - z0) < 0.003
    assert_healthy(sim)


@pytest.mark.parametrize("factor, rolls", [(2.0, True), (0.5, False)])
def test_turn_needs_pad_friction_above_pivot_torsion(factor, rolls):
    """The rollers' friction bound 2 mu s N^m r_o (eq. 6 at both rollers, lever r_o from the grasp
    axis) must beat the pivot pad's torsional friction TORSION_M N_3: mu* equates them. Twice mu*
    rolls without slip; half mu* leaves the object (nearly) still while the rollers slip."""
    probe = air_grasp("tomato", 1.5)
    n = probe.gripper.pad_normal_forces(probe.data)
    r_o = np.mean([c[1] for c in rolling_prediction(probe)[1].values()])
    f = FingerParams()
    s = OBJECTS["tomato"].pad_friction_scale
    mu_star = TORSION_M * n[2] / (s * r_o * (n[0] ** f.friction_exponent + n[1] ** f.friction_exponent))
    sim = air_grasp("tomato", 1.5, FingerParams(friction_coeff=factor * mu_star))
    sim.model.opt.gravity[:] = 0.0  # weightless: the friction cone is all the turn's
    w, pred = roll(sim, 0.6)
    if rolls:
        assert w == pytest.approx(pred, rel=ROLL_TOL)
    else:
        assert abs(w) < 0.05 * pred  # slips: turns less than 5 % of rolling
    assert_healthy(sim)


def test_no_turn_at_zero_roll_command():
    sim = air_grasp("egg", 1.0)
    d = sim.data
    q0 = d.xquat[sim.object_body].copy()
    for _ in range(500):  # 1 s holding its weight
        sim.substep()
    mujoco.mj_kinematics(sim.model, d)
    turn = turn_about_axis(d.xquat[sim.object_body], q0, sim.gripper.grasp_axis(d))
    assert abs(turn) < 1e-3  # [rad]
    assert np.abs(sim.gripper.roller_rates(d)).max() < 1e-3
    assert_healthy(sim)


# ------------------------------------------------------------------------- v0 untouched
def test_plain_build_is_unchanged():
    a = build_pickplace_spec(("egg", "tomato")).to_xml()
    b = build_pickplace_spec(("egg", "tomato"), rolling_fingertips=False).to_xml()
    assert a == b
    m = build_pickplace_spec(("egg",)).compile()
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "gripper/roller_1") == -1
    with pytest.raises(ValueError, match="rolling_fingertips"):
        build_pickplace_spec(("egg",), rolling_fingertips="yes")


class _ExplicitPlainEnv(PickPlaceEnv):
    def _make_sim(self, objects, **kwargs):
        return PickPlaceSim(objects, rolling_fingertips=False, **kwargs)


def test_v0_env_unchanged():
    env = gym.make("Huminitive-PickPlace-v0")
    ref = _ExplicitPlainEnv()
    assert env.observation_space.shape == (59,) == (sum(n for _, n, _ in V0_LAYOUT),)
    assert env.action_space.shape == (5,)
    acts = np.random.default_rng(3).uniform(-1, 1, (40, 5)).astype(np.float32)
    o1, _ = env.reset(seed=5)
    o2, _ = ref.reset(seed=5)
    assert np.array_equal(o1, o2)
    for a in acts:
        assert np.array_equal(env.step(a)[0], ref.step(a)[0])
    env.close()
    ref.close()


# ---------------------------------------------------------------------------- the env
def _section(title: str) -> str:
    doc = inspect.cleandoc(PickRotatePlaceEnv.__doc__)
    m = re.search(rf"^## {re.escape(title)}[ \t]*$(.*?)(?=^## |\Z)", doc, re.M | re.S)
    assert m, title
    return m.group(1)


def _rows(section: str) -> list[list[str]]:
    rows = [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in section.splitlines()
            if ln.strip().startswith("|")]
    return rows[2:]


def test_doc_tables_match_spaces():
    env = gym.make(ENV_ID)
    obs_sec, act_sec = _section("Observation Space"), _section("Action Space")
    assert f"(({env.observation_space.shape[0]},)" in obs_sec.replace("Box(-inf, inf, ", "(")
    assert f"Box(-1, 1, ({env.action_space.shape[0]},), float32)" in act_sec
    start = 0
    rows = _rows(obs_sec)
    assert len(rows) == len(OBS_LAYOUT)
    for (idx, _, unit), (name, n, unit_layout) in zip(rows, OBS_LAYOUT):
        lo, _, hi = idx.partition("-")
        assert int(lo) == start and int(hi or lo) - int(lo) + 1 == n, name
        assert unit == unit_layout, name
        start += n
    assert start == env.observation_space.shape[0] == 66
    assert [r[0] for r in _rows(_section("Rewards"))] == list(REWARD_TERMS)
    assert [r[0] for r in _rows(act_sec)] == ["0-3", "4", "5"]
    env.close()


def test_observation_values_and_reward_sum():
    env = gym.make(ENV_ID, object="tomato")
    u = env.unwrapped
    obs, info = env.reset(seed=2)
    pol = RotateBaselinePolicy()
    for _ in range(150):
        obs, r, te, tr, info = env.step(pol.predict(obs)[0])
        d = u.data
        for k in (1, 2):
            assert obs[61 + k] == pytest.approx(d.joint(f"gripper/roller_{k}").qpos[0], abs=1e-5)
            assert obs[63 + k] == pytest.approx(d.joint(f"gripper/roller_{k}").qvel[0], abs=1e-4)
        assert obs[59] == pytest.approx(info["turn"], abs=1e-6)
        assert obs[60] == pytest.approx(info["target_turn"], abs=1e-6)
        assert obs[TURN_ERROR] == pytest.approx(info["turn_error"], abs=1e-6)
        assert r == pytest.approx(sum(info[f"reward_{t}"] for t in REWARD_TERMS), abs=1e-9)
    assert info["reward_turn"] > 0.0  # grasped by now
    env.close()


def test_gymnasium_env_checker():
    from gymnasium.utils.env_checker import check_env
    check_env(gym.make(ENV_ID).unwrapped, skip_render_check=True)


def _trajectory(seed, n=120):
    env = gym.make(ENV_ID, object="egg")
    acts = np.random.default_rng(seed).uniform(-1, 1, (n, 6)).astype(np.float32)
    out = [env.reset(seed=seed)[0]]
    out += [env.step(a)[0] for a in acts]
    env.close()
    return np.array(out)


def test_same_seed_same_trajectory_bit_identical():
    a, b = _trajectory(7), _trajectory(7)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, _trajectory(8))


def test_pickle_mid_episode_continues_bit_identically():
    env = gym.make(ENV_ID, object="tomato").unwrapped
    obs, _ = env.reset(seed=4)
    pol = RotateBaselinePolicy()
    for _ in range(120):  # grasped and turning
        obs, *_ = env.step(pol.predict(obs)[0])
    clone = pickle.loads(pickle.dumps(env))
    acts = np.random.default_rng(0).uniform(-1, 1, (30, 6)).astype(np.float32)
    for a in acts:
        assert np.array_equal(env.step(a)[0], clone.step(a)[0])


@pytest.mark.parametrize("obj", ["egg", "tomato"])
def test_baseline_turns_and_places(obj):
    for seed in (0, 1):
        env = gym.make(ENV_ID, object=obj)
        obs, info = env.reset(seed=seed)
        pol = RotateBaselinePolicy()
        for _ in range(600):
            obs, r, te, tr, info = env.step(pol.predict(obs)[0])
            if te or tr:
                break
        env.close()
        assert info["is_success"], (obj, seed, info["turn_error"], info["placement_error"])
        assert abs(info["turn_error"]) < 0.1 and abs(info["target_turn"]) > 0.2


def test_compiled_kernel_equals_python_path_with_rolling_fingertips():
    from huminitive_env.fast_step import kernel_available

    if not kernel_available():
        pytest.skip("compiled kernel not built")
    runs = []
    for compiled in (True, False):
        sim = PickPlaceSim(("tomato",), rolling_fingertips=True, compiled=compiled)
        assert sim.compiled == compiled
        sim.reset()
        sim.place_object("tomato", XY, 0.3)
        rng = np.random.default_rng(5)
        traj = []
        for _ in range(40):  # random targets, grip and roll rates: arm, fingers and roller servos all move
            sim.q_target = sim.q_target + rng.uniform(-0.02, 0.02, 4)
            sim.gripper.set_grip(sim.data, rng.uniform(-1, 3))
            sim.gripper.set_roll_rate(sim.data, rng.uniform(-10, 10))
            sim.step(10)
            traj.append(np.concatenate([sim.data.qpos, sim.data.qvel, sim.data.ctrl]))
        runs.append(np.array(traj))
    assert np.array_equal(runs[0], runs[1])


def test_cli_baseline_task_pick_rotate_place_json(capsys):
    import json

    from huminitive_env.cli import main

    assert main(["baseline", "--task", "pick-rotate-place", "--object", "egg", "--episodes", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["env_id"] == ENV_ID and out["episodes"] == 1
    assert out["success_rate"] == 1.0 and out["turn_error_rad"] < 0.1
