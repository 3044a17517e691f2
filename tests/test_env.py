"""Contract tests of the Gymnasium environment ``Huminitive-PickPlace-v0``.

What is held here: registration and keyword checking, the documentation of the observation,
action and reward spaces (the Markdown tables of ``PickPlaceEnv.__doc__``) against the
spaces and against the values actually observed, the reward decomposition reported in
``info``, Gymnasium's and Stable-Baselines3's environment checkers, seeding and
determinism, pickling, vectorisation, headless rendering, numerical robustness, torque mode
and the PID baseline's success.

Run from ``tests/`` with ``MUJOCO_GL=egl``; ``-m "not slow"`` skips the 1e4-step runs.
"""

from __future__ import annotations

import ast
import copy
import inspect
import math
import pickle
import random
import re
import time
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import huminitive_env  # noqa: F401  (registers the environment)
from huminitive_env.baseline import PIDBaselinePolicy
from huminitive_env.envs.pick_place import OBS_LAYOUT, REWARD_TERMS, PickPlaceEnv
from huminitive_env.envs.pick_place_goal import flat_observation

ENV_ID = "Huminitive-PickPlace-v0"
GOAL_ID = "Huminitive-PickPlaceGoal-v0"
OBJECTS = ("egg", "tomato")
ARM = ("yaw", "shoulder", "elbow", "wrist")
GRIP = "gripper/"
N_OBS = sum(n for _, n, _ in OBS_LAYOUT)
INFO_FLAGS = ("is_success", "object_broken", "object_bruised")
INFO_FLOATS = ("peak_contact_force", "placement_error", "cycle_time", "joint_energy", "potential")
UNBOUNDED_OBS_NOTICES = (
    "A Box observation space minimum value is -infinity",
    "A Box observation space maximum value is infinity",
)


# ---------------------------------------------------------------------------------- helpers
def make(env_id=ENV_ID, **kwargs):
    return gym.make(env_id, **kwargs)


def obs_equal(a, b) -> bool:
    """Observations (arrays, or the goal env's dicts of arrays) equal bit for bit."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    return np.array_equal(a, b)


class BaselineOnFlat(PIDBaselinePolicy):
    """The PID baseline on either env: a goal env's Dict observation is flattened to v0's first."""

    def __init__(self, target_z: float = 0.0005):
        super().__init__()
        self.target_z = target_z  # the target marker's height (assets/pickplace/scene.xml) [m]

    def predict(self, observation, *args, **kwargs):
        if isinstance(observation, dict):
            observation = flat_observation(observation, self.target_z)
        return super().predict(observation, *args, **kwargs)


def mj_warnings(env) -> dict[str, int]:
    """MuJoCo's warning counters that fired (mj_resetData clears them: read before reset)."""
    d = env.unwrapped.data
    return {mujoco.mjtWarning(i).name: int(d.warning[i].number)
            for i in range(len(d.warning)) if d.warning[i].number}


def random_actions(seed: int, n: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (n, 5)).astype(np.float32)


def arm_actuators(model) -> list[int]:
    out = []
    for j in ARM:
        jid = model.joint(j).id
        out.append(next(a for a in range(model.nu) if model.actuator_trnid[a, 0] == jid
                        and model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT))
    return out


def rollout(env, seed: int, n_steps: int, actions=None, policy_factory=None, reset_on_end=True,
            between=None):
    """Step ``env`` from ``reset(seed=seed)``; returns a list of per-step records.

    Actions come from ``actions`` (array) or from a fresh ``policy_factory()`` per episode.
    Each record holds (obs_before, action, obs, reward, terminated, truncated, info).
    ``between()`` is called before every reset and step (to meddle with global RNGs).
    """
    if between:
        between()
    obs, info = env.reset(seed=seed)
    policy = policy_factory() if policy_factory else None
    records = [("reset", None, obs, None, False, False, info)]
    for k in range(n_steps):
        a = actions[k] if policy is None else policy.predict(obs)[0]
        if between:
            between()
        obs2, r, te, tr, info = env.step(a)
        records.append((obs, a, obs2, r, te, tr, info))
        obs = obs2
        if te or tr:
            if not reset_on_end:
                break
            if between:
                between()
            obs, info = env.reset()
            policy = policy_factory() if policy_factory else None
            records.append(("reset", None, obs, None, False, False, info))
    return records


def assert_records_identical(ra, rb):
    assert len(ra) == len(rb)
    for k, (a, b) in enumerate(zip(ra, rb)):
        assert obs_equal(a[2], b[2]), f"observation differs at record {k}"
        assert a[3] == b[3] and a[4] == b[4] and a[5] == b[5], f"reward/flags differ at record {k}"
        assert a[6].keys() == b[6].keys()
        for key in a[6]:
            assert np.array_equal(a[6][key], b[6][key]), f"info[{key!r}] differs at record {k}"


def truth(env) -> dict[str, np.ndarray]:
    """The documented observation quantities read from MuJoCo by name (not via the env)."""
    u = env.unwrapped
    d = u.data
    obj = u.sim.active_object
    free = d.joint(f"{obj}/object")
    return {
        "joint_pos": np.array([d.joint(j).qpos[0] for j in ARM]),
        "joint_vel": np.array([d.joint(j).qvel[0] for j in ARM]),
        "finger_pos": np.array([d.joint(f"{GRIP}finger_{i}").qpos[0] for i in (1, 2, 3)]),
        "finger_vel": np.array([d.joint(f"{GRIP}finger_{i}").qvel[0] for i in (1, 2, 3)]),
        "pad_deflection": np.array([d.joint(f"{GRIP}pad_{i}").qpos[0] for i in (1, 2, 3)]),
        "pad_deflection_vel": np.array([d.joint(f"{GRIP}pad_{i}").qvel[0] for i in (1, 2, 3)]),
        "pad_force": np.array([d.sensor(f"{GRIP}pad_{i}_touch").data[0] for i in (1, 2, 3)]),
        "object_pos": free.qpos[:3].copy(),
        "object_quat": free.qpos[3:7].copy(),
        "object_linvel": free.qvel[:3].copy(),
        "object_angvel": free.qvel[3:6].copy(),
        "target_pos": d.site("target").xpos.copy(),
        "tool_pos": d.site(f"{GRIP}grasp_center").xpos.copy(),
        "object_id": np.array([OBJECTS.index(obj)], dtype=float),
    }


def obs_slices() -> dict[str, slice]:
    out, i = {}, 0
    for name, n, _ in OBS_LAYOUT:
        out[name] = slice(i, i + n)
        i += n
    return out


S = obs_slices()


# ----------------------------------------------------------------------- 1. registration
def test_registration():
    spec = gym.spec(ENV_ID)
    assert isinstance(spec.entry_point, str)
    assert spec.entry_point == "huminitive_env.envs.pick_place:PickPlaceEnv"
    assert spec.max_episode_steps == 600  # documented: truncated after 600 steps (12 s)
    env = make()
    try:
        assert isinstance(env.unwrapped, PickPlaceEnv)
        assert isinstance(env, gym.wrappers.TimeLimit)
        assert env.spec.max_episode_steps == 600
        assert env.unwrapped.dt == pytest.approx(0.02)
        assert env.metadata["render_fps"] == 50
    finally:
        env.close()
    # importing twice does not re-register (no "overriding environment" warning)
    import importlib
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        importlib.reload(huminitive_env)


@pytest.mark.parametrize("control_mode", ["joint_delta", "torque"])
@pytest.mark.parametrize("reward", ["dense", "sparse"])
@pytest.mark.parametrize("obj", ["egg", "tomato", "random"])
def test_make_variants(obj, reward, control_mode):
    env = make(object=obj, reward=reward, control_mode=control_mode)
    try:
        u = env.unwrapped
        assert (u.object_mode, u.reward_mode, u.control_mode) == (obj, reward, control_mode)
        assert env.observation_space.shape == (N_OBS,) and env.observation_space.dtype == np.float32
        assert env.action_space == gym.spaces.Box(-1.0, 1.0, (5,), np.float32)
        obs, info = env.reset(seed=11)
        assert env.observation_space.contains(obs)
        assert info["object"] in (OBJECTS if obj == "random" else (obj,))
        for a in random_actions(0, 3):
            obs, r, te, tr, info = env.step(a)
            assert env.observation_space.contains(obs)
            assert isinstance(r, float) and math.isfinite(r)
    finally:
        env.close()


@pytest.mark.parametrize("kwargs, keyword", [
    (dict(object="apple"), "object"),
    (dict(object=None), "object"),
    (dict(object="Egg"), "object"),
    (dict(reward="shaped"), "reward"),
    (dict(control_mode="velocity"), "control_mode"),
    (dict(frame_skip=0), "frame_skip"),
    (dict(frame_skip=-3), "frame_skip"),
    (dict(frame_skip=2.5), "frame_skip"),
    (dict(max_joint_delta=0.0), "max_joint_delta"),
    (dict(max_joint_delta=-0.1), "max_joint_delta"),
    (dict(max_joint_delta=float("nan")), "max_joint_delta"),
    (dict(max_joint_delta=float("inf")), "max_joint_delta"),
])
def test_bad_keywords_raise_value_error(kwargs, keyword):
    with pytest.raises(ValueError, match=keyword) as exc:
        make(**kwargs)
    value = next(iter(kwargs.values()))
    assert repr(value) in str(exc.value) or str(value) in str(exc.value)  # says what it got


def test_non_numeric_max_joint_delta_raises_value_error():
    with pytest.raises(ValueError, match="max_joint_delta"):
        make(max_joint_delta="fast")


@pytest.mark.parametrize("frame_skip", [5, 20])
def test_other_frame_skip_is_accepted(frame_skip):
    env = make(frame_skip=frame_skip)
    try:
        assert env.unwrapped.dt == pytest.approx(0.002 * frame_skip)
        assert env.metadata["render_fps"] == round(1 / env.unwrapped.dt)
        env.reset(seed=0)
        env.step(np.zeros(5, np.float32))
    finally:
        env.close()


# ------------------------------------------------------------------------ 2. the docstring
def _section(title: str) -> str:
    doc = inspect.cleandoc(PickPlaceEnv.__doc__)
    m = re.search(rf"^## {re.escape(title)}[ \t]*$(.*?)(?=^## |\Z)", doc, re.M | re.S)
    assert m, f"PickPlaceEnv.__doc__ has no '## {title}' section"
    return m.group(1)


def _table(section: str) -> tuple[list[str], list[list[str]]]:
    """First Markdown table of a section: (header cells, body rows of cells)."""
    rows: list[list[str]] = []
    for line in section.splitlines():
        line = line.strip()
        if not line.startswith("|"):
            if rows:
                break
            continue
        rows.append([c.strip() for c in line.strip("|").split("|")])
    assert len(rows) >= 3, "no Markdown table found"
    header, sep, *body = rows
    assert all(c and set(c) <= set("-: ") for c in sep), f"bad separator row {sep}"
    assert all(len(r) == len(header) for r in body), "ragged table"
    return header, body


def _index_range(cell: str) -> tuple[int, int]:
    m = re.fullmatch(r"(\d+)(?:\s*-\s*(\d+))?", cell)
    assert m, f"unparsable index cell {cell!r}"
    lo = int(m.group(1))
    return lo, int(m.group(2) or lo)


def _doc_box(section: str):
    m = re.search(r"`Box\(([^,]+),\s*([^,]+),\s*\((\d+),\),\s*(\w+)\)`", section)
    assert m, "no `Box(low, high, (n,), dtype)` line"
    return float(m.group(1)), float(m.group(2)), int(m.group(3)), np.dtype(m.group(4))


def test_doc_observation_table_matches_space_and_layout():
    env = make()
    try:
        space = env.observation_space
    finally:
        env.close()
    section = _section("Observation Space")
    low, high, n, dtype = _doc_box(section)
    assert (low, high, n, dtype) == (-np.inf, np.inf, space.shape[0], space.dtype)
    assert np.all(space.low == -np.inf) and np.all(space.high == np.inf)
    header, rows = _table(section)
    assert [h.lower() for h in header] == ["index", "observation", "unit"]
    expected_start = 0
    documented = []
    for idx, what, unit in rows:
        lo, hi = _index_range(idx)
        assert lo == expected_start, f"row {idx!r}: index ranges not contiguous (expected {expected_start})"
        assert hi >= lo
        expected_start = hi + 1
        documented.append((hi - lo + 1, unit, what))
    assert expected_start == space.shape[0], "table does not cover the observation exactly"
    assert len(documented) == len(OBS_LAYOUT)
    for (size, unit, what), (name, n_layout, unit_layout) in zip(documented, OBS_LAYOUT):
        assert size == n_layout, f"{name}: table size {size} != OBS_LAYOUT {n_layout} ({what})"
        assert unit == unit_layout, f"{name}: table unit {unit!r} != OBS_LAYOUT {unit_layout!r}"
    # the indices quoted elsewhere (docs, README, the baseline) are these
    assert (S["joint_pos"], S["joint_target"], S["pad_force"], S["object_pos"], S["target_pos"],
            S["object_to_target"], S["tool_pos"], S["tool_to_object"], S["object_id"]) == (
        slice(0, 4), slice(8, 12), slice(24, 27), slice(27, 30), slice(40, 43), slice(43, 46),
        slice(46, 49), slice(49, 52), slice(52, 53))


def test_baseline_reads_the_documented_indices():
    import huminitive_env.baseline as b
    assert (b.Q, b.QD, b.Q_TARGET, b.PAD_FORCE) == (S["joint_pos"], S["joint_vel"], S["joint_target"], S["pad_force"])
    assert (b.OBJ_POS, b.TARGET_POS, b.TOOL_POS) == (S["object_pos"], S["target_pos"], S["tool_pos"])
    assert b.OBJ_ID == S["object_id"].start


def test_doc_action_table_matches_space():
    env = make()
    try:
        space = env.action_space
    finally:
        env.close()
    section = _section("Action Space")
    low, high, n, dtype = _doc_box(section)
    assert (low, high, n, dtype) == (-1.0, 1.0, space.shape[0], space.dtype)
    assert np.all(space.low == -1) and np.all(space.high == 1)
    _, rows = _table(section)
    start = 0
    for row in rows:
        lo, hi = _index_range(row[0])
        assert lo == start
        start = hi + 1
    assert start == space.shape[0]


def test_doc_reward_table_lists_reward_terms():
    header, rows = _table(_section("Rewards"))
    assert header[0].lower() == "term"
    assert tuple(r[0] for r in rows) == REWARD_TERMS


def test_doc_arguments_table_defaults():
    """Every documented keyword exists with the documented default."""
    _, rows = _table(_section("Arguments"))
    params = inspect.signature(PickPlaceEnv.__init__).parameters
    for keyword, default, _ in rows:
        names = [k.strip() for k in keyword.split(",")]
        for name in names:
            assert name in params, f"documented keyword {name!r} is not accepted"
        actual = tuple(params[k].default for k in names)
        try:
            value = ast.literal_eval(default)
        except (ValueError, SyntaxError):  # a name such as ENV_JOINT_FRICTION
            import huminitive_env.envs.pick_place as pp
            value = getattr(pp, default)
        value = value if isinstance(value, tuple) and len(names) > 1 else (value,)
        assert actual == value, f"{keyword}: documented default {default!r}, actual {actual!r}"


def test_doc_arguments_table_is_complete():
    _, rows = _table(_section("Arguments"))
    documented = {k.strip() for row in rows for k in row[0].split(",")}
    accepted = set(inspect.signature(PickPlaceEnv.__init__).parameters) - {"self"}
    assert documented == accepted


def _check_obs_against_truth(env, obs, atol_derived=2e-6):
    t = truth(env)
    f32 = lambda x: np.asarray(x, dtype=np.float32)  # noqa: E731
    for name in ("joint_pos", "joint_vel", "finger_pos", "finger_vel", "pad_deflection",
                 "pad_deflection_vel", "pad_force", "object_pos", "object_quat", "object_linvel",
                 "object_angvel", "target_pos", "tool_pos", "object_id"):
        np.testing.assert_array_equal(obs[S[name]], f32(t[name]), err_msg=name)
    u = env.unwrapped
    if u.control_mode == "joint_delta":
        np.testing.assert_array_equal(obs[S["joint_target"]], f32(u.sim.q_target))
    else:  # documented: "torque mode: the joint angles"
        np.testing.assert_array_equal(obs[S["joint_target"]], obs[S["joint_pos"]])
    np.testing.assert_allclose(obs[43:46], obs[40:43] - obs[27:30], rtol=0, atol=atol_derived)
    np.testing.assert_allclose(obs[49:52], obs[27:30] - obs[46:49], rtol=0, atol=atol_derived)
    assert np.all(obs[24:27] >= 0.0), "pad normal forces are non-negative"
    assert abs(float(np.linalg.norm(obs[30:34])) - 1.0) < 1e-5, "unit quaternion"
    assert abs(obs[42]) < 0.005, "target is on the floor"
    # positions are those of the current state (not one physics substep behind)
    d2 = copy.copy(u.data)
    mujoco.mj_forward(u.model, d2)
    np.testing.assert_array_equal(obs[46:49], f32(d2.site(f"{GRIP}grasp_center").xpos), err_msg="tool_pos stale")
    np.testing.assert_array_equal(obs[40:43], f32(d2.site("target").xpos))


@pytest.mark.parametrize("obj, control_mode", [("egg", "joint_delta"), ("tomato", "joint_delta"),
                                               ("random", "torque")])
def test_observation_values_are_what_the_table_says(obj, control_mode):
    env = make(object=obj, control_mode=control_mode)
    try:
        obs, info = env.reset(seed=4)
        _check_obs_against_truth(env, obs)
        assert obs[52] == OBJECTS.index(info["object"])
        # along a baseline rollout (contact, lift) or random torques
        policy = PIDBaselinePolicy()
        acts = random_actions(4, 200) * 0.1
        for k in range(200):
            a = policy.predict(obs)[0] if control_mode == "joint_delta" else acts[k]
            obs, r, te, tr, info = env.step(a)
            if k % 10 == 0 or te:
                _check_obs_against_truth(env, obs)
                assert obs[52] == OBJECTS.index(info["object"])
            if te or tr:
                break
    finally:
        env.close()


def test_starting_state_distribution():
    """Documented starting state: home keyframe at rest, gripper open, object/target ranges."""
    env = make(object="random")
    try:
        u = env.unwrapped
        home = u.model.key("home").qpos
        home_arm = np.array([home[u.model.joint(j).qposadr[0]] for j in ARM], dtype=np.float32)
        seen, starts, targets, headings = set(), [], [], []
        for seed in range(40):
            obs, info = env.reset(seed=seed)
            seen.add(info["object"])
            np.testing.assert_array_equal(obs[0:4], home_arm)
            assert np.all(obs[4:8] == 0) and np.all(obs[12:24] == 0) and np.all(obs[24:27] == 0)
            assert np.all(obs[34:40] == 0), "object at rest"
            x, y = obs[27:29]
            tx, ty = obs[40:42]
            assert 0.36 <= x <= 0.46 and -0.22 <= y <= -0.10
            assert 0.36 <= tx <= 0.46 and 0.10 <= ty <= 0.22
            w, qx, qy, qz = obs[30:34]
            assert qx == 0 and qy == 0, "heading is a pure yaw"
            headings.append(2 * math.atan2(qz, w))
            starts.append((x, y))
            targets.append((tx, ty))
            assert info["cycle_time"] == 0.0 and info["joint_energy"] == 0.0
            assert all(info[f"reward_{t}"] == 0.0 for t in REWARD_TERMS)
            assert not any(info[f] for f in INFO_FLAGS)
        assert seen == set(OBJECTS), "object='random' draws both objects"
        assert len(set(starts)) == 40 and len(set(targets)) == 40
        assert np.ptp(headings) > np.pi, "heading ~ U(-pi, pi)"
    finally:
        env.close()


# ---------------------------------------------------------------------------- 3. rewards
def _check_info_types(info):
    for t in REWARD_TERMS:
        assert isinstance(info[f"reward_{t}"], float), t
    for f in INFO_FLAGS:
        assert type(info[f]) is bool, f
    for f in INFO_FLOATS:
        assert isinstance(info[f], float) and math.isfinite(info[f]) and info[f] >= 0.0, (f, info[f])
    assert info["object"] in OBJECTS


def rest_heights() -> dict[str, float]:
    """Resting height of each object's centre [m], read from the compiled model by name."""
    env = make(object="random")
    try:
        m = env.unwrapped.model
        return {o: float(m.qpos0[m.joint(f"{o}/object").qposadr[0] + 2]) for o in OBJECTS}
    finally:
        env.close()


REST_Z = rest_heights()


def doc_potentials(obs, info) -> dict[str, float]:
    """The stage potentials as the docstring's reward table defines them, from the observation."""
    c = lambda x: 0.05 / (0.05 + x)  # noqa: E731
    h = float(obs[29]) - REST_Z[info["object"]]
    e = math.hypot(float(obs[43]), float(obs[44]))
    d = float(np.linalg.norm(obs[49:52].astype(np.float64)))
    grasped = int(np.count_nonzero(obs[24:27] > 0.1)) >= 2 and h > 0.002
    intact = not (info["object_broken"] or info["object_bruised"])
    placed = e < 0.02 and abs(h) < 0.005 and intact
    held = grasped or placed
    return {"reach": 1.0 if held else c(d), "grasp": 0.5 if held else 0.0,
            "lift": min(max(h / 0.05, 0.0), 1.0) * (1.0 - c(e)) if grasped and not placed else 0.0,
            "transport": 2.0 * c(e) if held else 0.0, "place": 1.5 if placed else 0.0}


STAGES = ("reach", "grasp", "lift", "transport", "place")


def check_reward_contract(records, reward_mode, dt, gamma=0.99):
    """Every documented property of the reward terms and the info entries over a rollout."""
    prev = None
    prev_obs = None
    n_steps = 0
    for obs_before, a, obs, r, te, tr, info in records:
        assert {k for k in info if k.startswith("reward_")} == {f"reward_{t}" for t in REWARD_TERMS}
        _check_info_types(info)
        if isinstance(obs_before, str):  # a reset record
            assert info["cycle_time"] == 0.0 and info["joint_energy"] == 0.0
            assert all(info[f"reward_{t}"] == 0.0 for t in REWARD_TERMS)
            assert info["potential"] == pytest.approx(sum(doc_potentials(obs, info).values()), abs=1e-5)
            prev, prev_obs = info, obs
            continue
        n_steps += 1
        terms = {t: info[f"reward_{t}"] for t in REWARD_TERMS}
        assert isinstance(r, float) and math.isfinite(r)
        assert abs(sum(terms.values()) - r) <= 1e-9, (terms, r)
        # bookkeeping
        assert info["cycle_time"] - prev["cycle_time"] == pytest.approx(dt, abs=1e-9)
        assert info["joint_energy"] >= prev["joint_energy"]
        assert info["peak_contact_force"] >= prev["peak_contact_force"]
        e = math.hypot(obs[27] - obs[40], obs[28] - obs[41])
        assert info["placement_error"] == pytest.approx(e, abs=2e-6)
        damaged = info["object_broken"] or info["object_bruised"]
        if info["object"] == "egg":
            assert not info["object_bruised"]
        else:
            assert not info["object_broken"]
        assert te == (info["is_success"] or damaged), "terminated exactly on success or damage"
        new_damage = damaged and not (prev["object_broken"] or prev["object_bruised"])
        # the potential of the new state: the table's, 0 once terminated
        phi = {k: 0.0 for k in STAGES} if te else doc_potentials(obs, info)
        assert info["potential"] == pytest.approx(sum(phi.values()), abs=1e-5)
        if reward_mode == "sparse":
            assert terms["success"] == (1.0 if info["is_success"] else 0.0)
            assert terms["damage"] == (-1.0 if new_damage else 0.0)
            assert all(v == 0.0 for t, v in terms.items() if t not in ("success", "damage"))
        else:
            phi0 = doc_potentials(prev_obs, prev)
            for k in STAGES:  # shaping: gamma Phi(s') - Phi(s)
                assert terms[k] == pytest.approx(gamma * phi[k] - phi0[k], abs=1e-5), (k, terms[k], phi[k], phi0[k])
            shaped = sum(terms[k] for k in STAGES)
            assert shaped == pytest.approx(gamma * info["potential"] - prev["potential"], abs=1e-12)
            assert terms["success"] == (50.0 if info["is_success"] else 0.0)
            assert terms["damage"] == (-100.0 if new_damage else 0.0)
            pad_max = float(np.max(obs[24:27]))
            assert terms["force"] == pytest.approx(-0.1 * max(0.0, pad_max - 3.0), abs=1e-5)
            step_work = info["joint_energy"] - prev["joint_energy"]
            assert terms["energy"] == pytest.approx(-0.01 * step_work, abs=1e-12, rel=1e-9)
        prev, prev_obs = info, obs
    return n_steps


@pytest.fixture(scope="module")
def baseline_episodes():
    """PID-baseline episodes, cached: {(object, reward, seed): records}."""
    out = {}
    for obj, rw, seed in [("egg", "dense", 0), ("egg", "dense", 1), ("tomato", "dense", 0),
                          ("tomato", "dense", 1), ("egg", "sparse", 0), ("tomato", "sparse", 1)]:
        env = make(object=obj, reward=rw)
        try:
            out[obj, rw, seed] = (rollout(env, seed, 600, policy_factory=PIDBaselinePolicy,
                                          reset_on_end=False), env.unwrapped.dt)
        finally:
            env.close()
    return out


@pytest.mark.parametrize("reward", ["dense", "sparse"])
@pytest.mark.parametrize("obj", ["egg", "tomato", "random"])
def test_reward_terms_random_actions(obj, reward):
    env = make(object=obj, reward=reward)
    try:
        records = rollout(env, seed=2, n_steps=350, actions=random_actions(2, 350))
        assert check_reward_contract(records, reward, env.unwrapped.dt) == 350
    finally:
        env.close()


def test_reward_terms_pid_baseline(baseline_episodes):
    for (obj, rw, seed), (records, dt) in baseline_episodes.items():
        assert check_reward_contract(records, rw, dt) > 100, (obj, rw, seed)
    # the dense shaping is exercised: every stage's potential rose at some step, and success fired
    rose = {t for (o, rw, s), (records, _) in baseline_episodes.items() if rw == "dense"
            for rec in records for t in REWARD_TERMS if rec[6][f"reward_{t}"] > 0.0}
    assert {"reach", "grasp", "lift", "transport", "place", "success"} <= rose


def _squeeze(obj, seed=0, steps=250):
    """The baseline's cycle, but closing at the full 5 N per finger from the grasp phase on."""
    env = make(object=obj)
    try:
        obs, _ = env.reset(seed=seed)
        policy = PIDBaselinePolicy()
        squeezing, prev_info, info = False, None, None
        te = tr = False
        for _ in range(steps):
            a = policy.predict(obs)[0]
            squeezing = squeezing or policy.phase == "grasp"
            if squeezing:
                a[4] = 1.0
            obs, r, te, tr, info = env.step(a)
            if te or tr:
                break
            prev_info = info
        u = env.unwrapped
        gid = u.model.geom(f"{obj}/object").id
        finger_geoms = {u.model.geom(f"{GRIP}finger_{i}").id for i in (1, 2, 3)}
        finger_contacts = [i for i in range(u.data.ncon)
                           if gid in u.data.contact[i].geom and finger_geoms & set(u.data.contact[i].geom)]
        return te, obs, info, prev_info, finger_contacts
    finally:
        env.close()


def test_full_grip_bruises_tomato():
    """5 N per finger indents the tomato past 3 mm: bruised, damage -100 on that step, terminated."""
    te, obs, info, prev_info, _ = _squeeze("tomato")
    assert te and info["object_bruised"] and not info["object_broken"] and not info["is_success"]
    assert info["reward_damage"] == -100.0 and prev_info["reward_damage"] == 0.0


def test_full_grip_does_not_crack_egg():
    te, obs, info, _, _ = _squeeze("egg")
    assert not te and not info["object_broken"] and info["peak_contact_force"] < 25.0


def test_full_grip_goes_through_the_pads():
    te, obs, info, _, finger_contacts = _squeeze("egg")
    assert finger_contacts == [], "finger links touch the object directly"
    assert np.all(obs[24:27] > 4.0), "pads carry the 5 N squeeze"


def test_cycle_time_and_truncation():
    env = make()
    try:
        obs, info = env.reset(seed=1)
        dt = env.unwrapped.dt
        a = np.zeros(5, np.float32)
        a[4] = -1.0  # gripper open, arm held: nothing happens for 600 steps
        for k in range(1, 601):
            obs, r, te, tr, info = env.step(a)
            assert info["cycle_time"] == pytest.approx(k * dt, abs=1e-9)
            assert not te
            assert tr == (k == 600), "truncated by TimeLimit after exactly 600 steps (12 s)"
        assert info["cycle_time"] == pytest.approx(12.0, abs=1e-9)
    finally:
        env.close()


# ------------------------------------------------------------------------ 4. env checkers
@pytest.mark.parametrize("env_id, kwargs", [
    (ENV_ID, dict()), (ENV_ID, dict(object="random", reward="sparse")),
    (ENV_ID, dict(object="tomato", control_mode="torque")),
    # load-dependent friction: the joints' friction bound is reset with the episode (it was not)
    (ENV_ID, dict(joint_friction_model="load")),
    (GOAL_ID, dict()), (GOAL_ID, dict(object="random", reward="sparse", joint_friction_model="load"))])
def test_gymnasium_env_checker(env_id, kwargs):
    from gymnasium.utils.env_checker import check_env
    env = make(env_id, **kwargs)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped, skip_render_check=True)
        unexpected = [str(w.message) for w in caught
                      if not any(n in str(w.message) for n in UNBOUNDED_OBS_NOTICES)]
        assert unexpected == []
    finally:
        env.close()


@pytest.mark.parametrize("env_id, kwargs", [(ENV_ID, dict()), (ENV_ID, dict(object="random", control_mode="torque")),
                                            (ENV_ID, dict(joint_friction_model="load")),
                                            (GOAL_ID, dict()), (GOAL_ID, dict(object="random", reward="sparse"))])
def test_sb3_env_checker(env_id, kwargs):
    from stable_baselines3.common.env_checker import check_env
    env = make(env_id, **kwargs)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped, warn=True)
        assert [str(w.message) for w in caught] == []
    finally:
        env.close()


def test_make_reset_step_emit_no_warnings():
    """gym.make's passive checker and the env itself stay silent."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = make(object="random")
        env.reset(seed=0)
        for a in random_actions(0, 5):
            env.step(a)
        env.close()
    assert [str(w.message) for w in caught] == []


# -------------------------------------------------------------------------- 5. determinism
@pytest.mark.parametrize("env_id, kwargs", [
    (ENV_ID, dict(object="random")), (ENV_ID, dict(object="tomato", control_mode="torque")),
    (GOAL_ID, dict(object="random")), (GOAL_ID, dict(object="egg", control_mode="torque", reward="sparse"))])
def test_same_seed_same_actions_bit_identical(env_id, kwargs):
    acts = random_actions(7, 250)
    env_a, env_b = make(env_id, **kwargs), make(env_id, **kwargs)
    try:
        ra = rollout(env_a, 7, 250, actions=acts)
        rb = rollout(env_b, 7, 250, actions=acts)
        assert_records_identical(ra, rb)
        # re-seeding the same env reproduces the trajectory too
        rc = rollout(env_a, 7, 250, actions=acts)
        assert_records_identical(ra, rc)
    finally:
        env_a.close()
        env_b.close()


def test_baseline_bit_identical(baseline_episodes):
    env = make(object="egg")
    try:
        records = rollout(env, 0, 600, policy_factory=PIDBaselinePolicy, reset_on_end=False)
    finally:
        env.close()
    assert_records_identical(records, baseline_episodes["egg", "dense", 0][0])


def test_different_seeds_differ():
    env = make(object="egg")
    try:
        first = {}
        for seed in range(8):
            obs, _ = env.reset(seed=seed)
            first[seed] = obs.copy()
        for s1 in range(8):
            for s2 in range(s1 + 1, 8):
                assert not np.array_equal(first[s1][27:29], first[s2][27:29]), "start positions"
                assert not np.array_equal(first[s1][40:42], first[s2][40:42]), "target positions"
        # unseeded resets continue the seeded generator: reproducible and new
        env.reset(seed=3)
        o1, _ = env.reset()
        env.reset(seed=3)
        o2, _ = env.reset()
        np.testing.assert_array_equal(o1, o2)
        assert not np.array_equal(o1[27:29], first[3][27:29])
    finally:
        env.close()


def test_reset_uses_only_its_own_seed():
    """Global RNGs (numpy legacy, random) do not influence resets or steps."""
    acts = random_actions(5, 200)

    def meddle():
        np.random.seed(np.random.randint(1 << 30))
        random.seed(random.random())
        np.random.rand(7)
        random.random()

    env_a, env_b = make(object="random"), make(object="random")
    try:
        np.random.seed(0)
        random.seed(0)
        ra = rollout(env_a, 5, 200, actions=acts)
        np.random.seed(12345)
        random.seed(999)
        rb = rollout(env_b, 5, 200, actions=acts, between=meddle)
        assert_records_identical(ra, rb)
        # several unseeded episodes in a row also ignore the global generators
        env_a.reset(seed=9)
        env_b.reset(seed=9)
        for _ in range(5):
            meddle()
            oa, ia = env_a.reset()
            ob, ib = env_b.reset()
            np.testing.assert_array_equal(oa, ob)
            assert ia["object"] == ib["object"]
    finally:
        env_a.close()
        env_b.close()


# ----------------------------------------------------------------------------- 6. pickling
def _advance(env, seed, n, policy):
    obs, _ = env.reset(seed=seed)
    for _ in range(n):
        obs, r, te, tr, info = env.step(policy.predict(obs)[0])
        assert not (te or tr)
    return obs


def _continue(env, policy, obs, n):
    out = []
    for _ in range(n):
        obs, r, te, tr, info = env.step(policy.predict(obs)[0])
        out.append((obs, r, te, tr, info))
        if te or tr:
            break
    return out


def _arrays(obs) -> list[np.ndarray]:
    return [np.asarray(v, dtype=np.float64) for v in obs.values()] if isinstance(obs, dict) else [
        np.asarray(obs, dtype=np.float64)]


def _max_diff(ca, cb):
    diff = 0.0
    for (oa, ra, *_), (ob, rb, *_) in zip(ca, cb):
        for xa, xb in zip(_arrays(oa), _arrays(ob)):
            diff = max(diff, float(np.max(np.abs(xa - xb))))
        diff = max(diff, abs(ra - rb))
    return diff


def _pads(obs) -> np.ndarray:
    """Pad normal forces [N] of either env's observation."""
    return (obs["observation"] if isinstance(obs, dict) else obs)[24:27]


@pytest.mark.parametrize("env_id, wrapped", [(ENV_ID, True), (ENV_ID, False), (GOAL_ID, True)])
def test_pickle_mid_episode(env_id, wrapped):
    """A mid-episode clone (in contact, lifting) has the same state and keeps stepping."""
    env = make(env_id, object="tomato")
    try:
        policy = BaselineOnFlat()
        obs = _advance(env, 3, 150, policy)
        src = env if wrapped else env.unwrapped
        clone = pickle.loads(pickle.dumps(src))
        cu, u = clone.unwrapped, env.unwrapped
        assert type(clone) is type(src) and isinstance(cu, PickPlaceEnv)
        for field in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "xfrc_applied"):
            np.testing.assert_array_equal(getattr(cu.data, field), getattr(u.data, field), err_msg=field)
        assert cu.data.time == u.data.time
        np.testing.assert_array_equal(cu.sim.q_target, u.sim.q_target)
        assert cu.np_random.bit_generator.state == u.np_random.bit_generator.state
        assert vars(cu.sim.state) == vars(u.sim.state)
        c_obs = cu._get_obs()
        assert obs_equal(c_obs, obs)  # pad forces included: the whole MjData is restored
        # the clone keeps stepping, with finite results, and behaves like a fresh env after reset
        pol_c = copy.deepcopy(policy)
        for obs_c, r, te, tr, info in _continue(clone, pol_c, c_obs, 100):
            assert all(np.all(np.isfinite(x)) for x in _arrays(obs_c)) and math.isfinite(r)
        fresh = make(env_id, object="tomato")
        try:
            acts = random_actions(1, 30)
            assert_records_identical(rollout(clone, 8, 30, actions=acts), rollout(fresh, 8, 30, actions=acts))
        finally:
            fresh.close()
        clone.close()
    finally:
        env.close()


def test_pickle_observation_identical_in_contact():
    env = make(object="egg")
    try:
        obs = _advance(env, 3, 150, PIDBaselinePolicy())
        assert np.any(obs[24:27] > 0.1), "in contact"
        clone = pickle.loads(pickle.dumps(env.unwrapped))
        np.testing.assert_array_equal(clone._get_obs(), obs)
    finally:
        env.close()


def test_pickle_continuation_before_contact_is_bit_identical():
    """Pickled before any pad touches, the clone continues bit-identically (through the grasp)."""
    env = make(object="egg")
    try:
        policy = PIDBaselinePolicy()
        obs = _advance(env, 3, 20, policy)
        assert np.all(obs[24:27] == 0)
        clone = pickle.loads(pickle.dumps(env.unwrapped))
        ca = _continue(env.unwrapped, copy.deepcopy(policy), obs, 250)
        cb = _continue(clone, copy.deepcopy(policy), clone._get_obs(), 250)
        assert len(ca) == len(cb)
        assert any(np.any(o[24:27] > 0.1) for o, *_ in ca), "the continuation reaches contact"
        assert _max_diff(ca, cb) == 0.0
    finally:
        env.close()


@pytest.mark.parametrize("env_id", [ENV_ID, GOAL_ID])
def test_pickle_continuation_in_contact_is_bit_identical(env_id):
    """Pickled in contact, mid-grasp: the clone continues bit for bit (MjData, PID state, the Rf
    forces in xfrc_applied and the RNG are all restored), through the placing and success."""
    env = make(env_id, object="egg")
    try:
        policy = BaselineOnFlat()
        obs = _advance(env, 3, 150, policy)
        clone = pickle.loads(pickle.dumps(env.unwrapped))
        ca = _continue(env.unwrapped, copy.deepcopy(policy), obs, 400)
        cb = _continue(clone, copy.deepcopy(policy), clone._get_obs(), 400)
        assert np.any(_pads(obs) > 0.1), "pickled in contact"
        assert len(ca) == len(cb) and ca[-1][2] and ca[-1][4]["is_success"], "the continuation succeeds"
        assert _max_diff(ca, cb) == 0.0
        for (*_, ia), (*_, ib) in zip(ca, cb):  # the reward's bookkeeping (potentials, goal inputs) too
            assert ia.keys() == ib.keys() and all(np.array_equal(ia[k], ib[k]) for k in ia)
    finally:
        env.close()


# -------------------------------------------------------------------------- 7. vector envs
@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec(mode):
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, object="random")
    try:
        assert venv.single_observation_space.shape == (N_OBS,)
        assert venv.action_space.shape == (2, 5)
        obs, info = venv.reset(seed=[3, 4])
        assert obs.shape == (2, N_OBS) and obs.dtype == np.float32
        acts = random_actions(3, 20)
        for a in acts:
            obs, r, te, tr, info = venv.step(np.stack([a, -a]))
        assert obs.shape == (2, N_OBS) and r.shape == (2,) and np.all(np.isfinite(r))
        assert np.allclose(info["cycle_time"], 20 * 0.02)
        # sub-env 0 equals a single env with the same seed and actions
        single = make(object="random")
        try:
            o, _ = single.reset(seed=3)
            for a in acts:
                o, *_ = single.step(a)
            np.testing.assert_array_equal(obs[0], o)
        finally:
            single.close()
    finally:
        venv.close()


# ------------------------------------------------------------------------------ 8. render
def test_render_rgb_array_headless():
    env = make(render_mode="rgb_array", width=96, height=72)
    try:
        env.reset(seed=0)
        frame = env.render()
        assert isinstance(frame, np.ndarray)
        assert frame.shape == (72, 96, 3) and frame.dtype == np.uint8
        assert frame.std() > 5.0, "not a constant frame"
        for _ in range(30):
            env.step(np.array([1, 0, 0, 0, 1], np.float32))  # swing the base
        frame2 = env.render()
        assert frame2.shape == frame.shape
        assert np.any(frame2 != frame), "the picture follows the state"
        # a pickled renderer-owning env renders the same picture (up to GL rounding)
        clone = pickle.loads(pickle.dumps(env.unwrapped))
        frame3 = clone.render()
        assert frame3.shape == frame2.shape and frame3.dtype == np.uint8
        assert np.abs(frame3.astype(int) - frame2).mean() < 1.0
        clone.close()
    finally:
        env.close()


# -------------------------------------------------------------------------- 9. robustness
def _robust_run(obj, n_steps, seed):
    env = make(object=obj)
    try:
        acts = random_actions(seed, n_steps)
        obs, _ = env.reset(seed=seed)
        assert np.all(np.isfinite(obs))
        episodes = 1
        t0 = time.perf_counter()
        for k in range(n_steps):
            obs, r, te, tr, info = env.step(acts[k])
            if not (np.all(np.isfinite(obs)) and math.isfinite(r)):
                pytest.fail(f"{obj}: non-finite observation/reward at step {k}")
            if te or tr:
                assert mj_warnings(env) == {}, f"{obj}: MuJoCo warnings in episode {episodes}"
                obs, _ = env.reset()
                episodes += 1
        wall = time.perf_counter() - t0
        assert mj_warnings(env) == {}
        return wall, episodes
    finally:
        env.close()


@pytest.mark.parametrize("obj", OBJECTS)
def test_random_actions_no_mujoco_warnings_short(obj):
    _robust_run(obj, 1500, seed=21)


@pytest.mark.slow
@pytest.mark.parametrize("obj", OBJECTS)
def test_random_actions_no_mujoco_warnings_1e4(obj, record_property):
    wall, episodes = _robust_run(obj, 10_000, seed=42)
    record_property("steps_per_second", 1e4 / wall)
    print(f"\n{obj}: 1e4 random steps ({episodes} episodes) in {wall:.1f} s = {1e4 / wall:.0f} steps/s")


BAD_ACTIONS = [
    np.full(5, np.nan, np.float32),
    np.array([0, 0, np.nan, 0, 0], np.float32),
    np.array([0, np.inf, 0, 0, 0]),
    np.array([0, 0, 0, 0, -np.inf]),
    np.zeros(4, np.float32),
    np.zeros(6, np.float32),
    np.float32(0.0),
    np.zeros((2, 5), np.float32),
    [],
]


def test_invalid_actions_raise_and_leave_env_usable():
    """Each bad action raises ValueError and changes nothing: the env stays bit-identical to a
    reference env that never saw it."""
    acts = random_actions(6, 2 * len(BAD_ACTIONS) + 5)
    env, ref = make(), make()
    try:
        env.reset(seed=6)
        ref.reset(seed=6)
        for k, a in enumerate(acts):
            if k % 2 == 0 and k // 2 < len(BAD_ACTIONS):
                bad = BAD_ACTIONS[k // 2]
                with pytest.raises(ValueError):
                    env.step(bad)
            out, out_ref = env.step(a), ref.step(a)
            np.testing.assert_array_equal(out[0], out_ref[0])
            assert out[1:4] == out_ref[1:4]
            assert out[4]["cycle_time"] == out_ref[4]["cycle_time"]
    finally:
        env.close()
        ref.close()


@pytest.mark.parametrize("shape", [(1, 5), (5, 1)])
def test_batched_action_shape_rejected(shape):
    env = make()
    try:
        env.reset(seed=0)
        with pytest.raises(ValueError):
            env.step(np.zeros(shape, np.float32))
    finally:
        env.close()


def test_out_of_range_actions_are_clipped():
    acts = random_actions(8, 40)
    env_a, env_b = make(), make()
    try:
        ra = rollout(env_a, 8, 40, actions=acts * 3.0)
        rb = rollout(env_b, 8, 40, actions=np.clip(acts * 3.0, -1, 1))
        assert_records_identical(ra, rb)
    finally:
        env_a.close()
        env_b.close()


# ------------------------------------------------------------------------- 10. torque mode
def test_torque_mode_action_scaling():
    env = make(control_mode="torque")
    try:
        u = env.unwrapped
        acts = arm_actuators(u.model)
        limit = u.model.actuator_ctrlrange[acts, 1]
        np.testing.assert_array_equal(limit, 50.0)  # documented: a * 50 N m
        np.testing.assert_array_equal(u.model.actuator_ctrlrange[acts, 0], -50.0)
        grip = u.model.actuator(f"{GRIP}grip").id
        env.reset(seed=0)
        for a, tau, g in [([1, 1, 1, 1, 1], [50, 50, 50, 50], 5.0),
                          ([-1, -1, -1, -1, -1], [-50, -50, -50, -50], -2.0),
                          ([0.5, -0.25, 0, 0.1, 0], [25, -12.5, 0, 5], 1.5),
                          ([4, -4, 2, -9, 7], [50, -50, 50, -50], 5.0)]:
            env.step(np.array(a, np.float32))
            np.testing.assert_allclose(u.data.ctrl[acts], tau, rtol=1e-6)
            np.testing.assert_allclose(u.data.actuator_force[acts], tau, rtol=1e-6)
            assert u.data.ctrl[grip] == pytest.approx(g)
    finally:
        env.close()


def test_joint_delta_action_scaling():
    env = make(max_joint_delta=0.02)
    try:
        u = env.unwrapped
        grip = u.model.actuator(f"{GRIP}grip").id
        obs, _ = env.reset(seed=0)
        a = np.array([1, -1, 0.5, 0, -1], np.float32)
        obs2, *_ = env.step(a)
        np.testing.assert_allclose(obs2[8:12] - obs[8:12], 0.02 * a[:4], atol=1e-6)
        assert u.data.ctrl[grip] == pytest.approx(-2.0)
        env.step(np.array([0, 0, 0, 0, 1], np.float32))
        assert u.data.ctrl[grip] == pytest.approx(5.0)
        # targets are clipped to the joint range
        for _ in range(300):  # 6 rad of commanded travel
            obs, *_ = env.step(np.array([1, 1, 1, 1, -1], np.float32))
        hi = np.array([u.model.joint(j).range[1] for j in ARM], np.float32)
        np.testing.assert_allclose(obs[8:12], hi, atol=1e-6)
    finally:
        env.close()


def test_torque_mode_zero_action_is_consistent():
    """Zero torque: gravity (> 0.5 N m breakaway) lowers the arm onto the floor, where it rests."""
    env = make(control_mode="torque")
    try:
        obs0, _ = env.reset(seed=0)
        u = env.unwrapped
        lo = np.array([u.model.joint(j).range[0] for j in ARM])
        hi = np.array([u.model.joint(j).range[1] for j in ARM])
        for _ in range(300):
            obs, r, te, tr, info = env.step(np.zeros(5, np.float32))
            assert np.all(np.isfinite(obs)) and math.isfinite(r)
            assert np.all(obs[0:4] >= lo - 0.02) and np.all(obs[0:4] <= hi + 0.02)
            np.testing.assert_array_equal(obs[8:12], obs[0:4])
        assert mj_warnings(env) == {}
        # Gravity has no torque about the vertical yaw axis; the fingers landing on the floor can
        # twist it only by the friction of that contact against the 0.5 N m breakaway (tens of urad).
        assert abs(obs[0] - obs0[0]) < 1e-3, "no gravity torque about the vertical yaw axis"
        assert np.all(np.abs(obs[4:8]) < 1e-3), "comes to rest"
        assert obs[48] > 0.0, "tool point stays above the floor"
    finally:
        env.close()


@pytest.mark.parametrize("yaw_torque, moves", [(0.0, False), (0.25, False), (0.45, False), (0.6, True)])
def test_torque_mode_gravity_compensation_and_yaw_breakaway(yaw_torque, moves):
    """Gravity-compensating torques hold the arm; the yaw joint sticks below 0.5 N m breakaway."""
    env = make(control_mode="torque")
    try:
        u = env.unwrapped
        dofs = [u.model.joint(j).dofadr[0] for j in ARM]
        obs0, _ = env.reset(seed=0)
        for _ in range(100):
            tau = u.data.qfrc_bias[dofs].copy()
            tau[0] = yaw_torque
            obs, *_ = env.step(np.concatenate([tau / 50.0, [-1.0]]).astype(np.float32))
        np.testing.assert_allclose(obs[1:4], obs0[1:4], atol=1e-4)
        if moves:
            assert abs(obs[0] - obs0[0]) > 0.01
        else:
            assert abs(obs[0] - obs0[0]) < 1e-4
        assert mj_warnings(env) == {}
    finally:
        env.close()


# ---------------------------------------------------------------------- 11. the baseline
@pytest.mark.parametrize("key", [("egg", "dense", 0), ("egg", "dense", 1), ("tomato", "dense", 0),
                                 ("tomato", "dense", 1), ("egg", "sparse", 0), ("tomato", "sparse", 1)])
def test_pid_baseline_succeeds(baseline_episodes, key):
    records, _ = baseline_episodes[key]
    _, _, obs, r, te, tr, info = records[-1]
    assert te and not tr
    assert info["is_success"] and not info["object_broken"] and not info["object_bruised"]
    assert info["placement_error"] < 0.02
    assert info["object"] == key[0]
    assert info["peak_contact_force"] < 25.0
    assert info["cycle_time"] < 12.0
    assert np.all(obs[24:27] < 0.01), "released"
    if key[1] == "sparse":
        assert sum(rec[3] for rec in records[1:]) == 1.0
