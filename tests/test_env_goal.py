"""Huminitive-PickPlaceGoal-v0: the goal-conditioned variant (issue 13, point 2).

Held here: the Dict observation and its documented table, that it is Huminitive-PickPlace-v0
underneath (flat_observation rebuilds v0's observation bit for bit, same rewards), the GoalEnv
contract (compute_reward / compute_terminated / compute_truncated equal the step's values, single
and vectorised over lists and arrays of info dicts, damage and release included), relabelling
(the reward compute_reward gives for another goal is the one the same transition earns with the
target put there), and SB3's HerReplayBuffer with TQC. Gymnasium's and SB3's checkers, the
determinism and the pickle tests of the goal env are in test_env.py (parametrised over both ids).

Run from ``tests/`` with ``MUJOCO_GL=egl``.
"""

from __future__ import annotations

import inspect
import re

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import huminitive_env  # noqa: F401  (registers the environments)
from huminitive_env.baseline import PIDBaselinePolicy
from huminitive_env.envs import shaping
from huminitive_env.envs.pick_place import OBS_LAYOUT as V0_LAYOUT
from huminitive_env.envs.pick_place_goal import OBS_LAYOUT, REWARD_INPUTS, PickPlaceGoalEnv

GOAL_ID = "Huminitive-PickPlaceGoal-v0"
V0_ID = "Huminitive-PickPlace-v0"


def baseline_actions(obj: str, seed: int, squeeze: bool = False) -> list[np.ndarray]:
    """The PID baseline's actions on v0 (with ``squeeze``: 5 N per finger from the grasp on)."""
    env = gym.make(V0_ID, object=obj)
    try:
        obs, _ = env.reset(seed=seed)
        policy, actions = PIDBaselinePolicy(), []
        while True:
            a = policy.predict(obs)[0].copy()
            if squeeze and policy.phase not in ("approach", "descend"):
                a[4] = 1.0
            actions.append(a)
            obs, r, te, tr, info = env.step(a)
            if te or tr:
                return actions
    finally:
        env.close()


def replay(env_id: str, obj: str, seed: int, actions, target_xy=None):
    """Step ``actions`` from reset(seed); ``target_xy`` moves the target there after the reset."""
    env = gym.make(env_id, object=obj)
    obs, info = env.reset(seed=seed)
    if target_xy is not None:
        u = env.unwrapped
        u.model.site_pos[u._target_site, :2] = target_xy
        mujoco.mj_kinematics(u.model, u.data)
    steps = []
    for a in actions:
        obs2, r, te, tr, info2 = env.step(a)
        steps.append((obs, a, obs2, r, te, tr, info2))
        obs = obs2
        if te or tr:
            break
    return env, steps


@pytest.fixture(scope="module")
def egg_episode():
    acts = baseline_actions("egg", 4)
    env, steps = replay(GOAL_ID, "egg", 4, acts)
    return acts, env, steps


# ------------------------------------------------------------------ spaces and documentation
def test_registration_and_spaces():
    spec = gym.spec(GOAL_ID)
    assert spec.entry_point == "huminitive_env.envs.pick_place_goal:PickPlaceGoalEnv"
    assert spec.max_episode_steps == 600
    env = gym.make(GOAL_ID)
    try:
        space = env.observation_space
        assert isinstance(space, gym.spaces.Dict)
        assert set(space.spaces) == {"observation", "achieved_goal", "desired_goal"}
        assert space["observation"].shape == (53,) and space["observation"].dtype == np.float32
        for key in ("achieved_goal", "desired_goal"):
            assert space[key].shape == (3,) and space[key].dtype == np.float64
        assert env.action_space == gym.spaces.Box(-1.0, 1.0, (5,), np.float32)
        obs, info = env.reset(seed=0)
        assert space.contains(obs)
        assert info["reward_inputs"].shape == (len(REWARD_INPUTS),)
    finally:
        env.close()


def test_doc_observation_table():
    doc = inspect.cleandoc(PickPlaceGoalEnv.__doc__)
    section = re.search(r"^## Observation Space$(.*?)^## ", doc, re.M | re.S).group(1)
    rows = [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in section.splitlines()
            if ln.strip().startswith("|")][2:]
    assert len(rows) == len(OBS_LAYOUT)
    v0_doc = {name: None for name, _, _ in V0_LAYOUT}
    start = 0
    for (idx, what, unit), (name, n, unit_layout) in zip(rows, OBS_LAYOUT):
        lo, _, hi = idx.partition("-")
        assert int(lo) == start and int(hi or lo) - int(lo) + 1 == n, name
        assert unit == unit_layout, name
        assert name in v0_doc
        start += n
    assert start == 53
    assert "`Box(-inf, inf, (53,), float32)`" in section
    assert [n for n, _, _ in V0_LAYOUT if n not in {m for m, _, _ in OBS_LAYOUT}] == ["target_pos", "object_to_target"]


# ------------------------------------------------------------------ it is v0 underneath
def test_same_episode_as_v0(egg_episode):
    acts, env, steps = egg_episode
    ref, ref_steps = replay(V0_ID, "egg", 4, acts)
    u = env.unwrapped
    assert len(steps) == len(ref_steps) and steps[-1][4] and steps[-1][6]["is_success"]
    for (o, _, o2, r, te, tr, info), (ro, _, ro2, rr, rte, rtr, rinfo) in zip(steps, ref_steps):
        np.testing.assert_array_equal(u.flat_observation(o2), ro2)  # bit for bit
        assert (te, tr) == (rte, rtr)
        assert r == pytest.approx(rr, abs=1e-12)  # e from the goals (sqrt) vs v0's hypot: rounding
        assert set(info) - set(rinfo) == {"reward_inputs"}
        assert info["is_success"] == rinfo["is_success"] and info["cycle_time"] == rinfo["cycle_time"]
    ref.close()


# ------------------------------------------------------------------ the GoalEnv contract
def _contract(env, steps):
    u = env.unwrapped
    ags = np.array([s[2]["achieved_goal"] for s in steps])
    dgs = np.array([s[2]["desired_goal"] for s in steps])
    infos = [s[6] for s in steps]
    rewards = np.array([s[3] for s in steps])
    for (_, _, o2, r, te, tr, info) in steps:  # one transition at a time: exactly the step's values
        assert u.compute_reward(o2["achieved_goal"], o2["desired_goal"], info) == r
        assert u.compute_terminated(o2["achieved_goal"], o2["desired_goal"], info) == te
        assert u.compute_truncated(o2["achieved_goal"], o2["desired_goal"], info) is False and tr is False
        terms = u.compute_reward_terms(o2["achieved_goal"], o2["desired_goal"], info)
        assert {k: float(v) for k, v in terms.items()} == {k: info[f"reward_{k}"] for k in u.reward_terms}
    # vectorised: an array of info dicts (as HerReplayBuffer passes), a list, and 2-D batches
    for batch in (np.array(infos), infos, tuple(infos)):
        out = u.compute_reward(ags, dgs, batch)
        assert isinstance(out, np.ndarray) and out.shape == (len(steps),)
        np.testing.assert_array_equal(out, rewards)
        np.testing.assert_array_equal(u.compute_terminated(ags, dgs, batch), [s[4] for s in steps])
        np.testing.assert_array_equal(u.compute_truncated(ags, dgs, batch), np.zeros(len(steps), bool))
    n = len(steps) // 2 * 2
    grid = np.array(infos[:n], dtype=object).reshape(2, -1)
    out = u.compute_reward(ags[:n].reshape(2, -1, 3), dgs[:n].reshape(2, -1, 3), grid)
    np.testing.assert_array_equal(out, rewards[:n].reshape(2, -1))
    return rewards


def test_compute_functions_equal_the_step_values(egg_episode):
    _, env, steps = egg_episode
    rewards = _contract(env, steps)
    assert rewards[-1] > shaping.SUCCESS_BONUS - shaping.PHI_MAX  # the release ends in the bonus


def test_compute_functions_with_damage_and_sparse_reward():
    acts = baseline_actions("tomato", 2, squeeze=True)
    for reward in ("dense", "sparse"):
        env = gym.make(GOAL_ID, object="tomato", reward=reward)
        env.reset(seed=2)
        steps = []
        obs = None
        for a in acts:
            obs2, r, te, tr, info = env.step(a)
            steps.append((obs, a, obs2, r, te, tr, info))
            obs = obs2
        assert steps[-1][4] and steps[-1][6]["object_bruised"], "the squeeze bruises the tomato"
        rewards = _contract(env, steps)
        assert rewards[-1] <= (-shaping.DAMAGE_PENALTY if reward == "dense" else -1.0)
        env.close()


def test_missing_info_is_a_clear_error(egg_episode):
    _, env, steps = egg_episode
    o2 = steps[0][2]
    with pytest.raises(ValueError, match="copy_info_dict=True"):
        env.unwrapped.compute_reward(o2["achieved_goal"], o2["desired_goal"], {})
    with pytest.raises(ValueError, match="reward_inputs"):
        env.unwrapped.compute_reward(np.array([o2["achieved_goal"]] * 2), np.array([o2["desired_goal"]] * 2), [{}, {}])


# ------------------------------------------------------------------ relabelling
def test_relabelled_reward_is_the_reward_under_that_goal(egg_episode):
    """compute_reward with another desired goal = the step rewards of the same actions replayed
    with the target moved there (the target marker has no physics), bit for bit, every term."""
    acts, env, steps = egg_episode
    u = env.unwrapped
    target = steps[0][2]["desired_goal"]
    moved = target[:2] + np.array([0.05, -0.03])  # 5.8 cm off: never placed there
    other_env, other = replay(GOAL_ID, "egg", 4, acts, target_xy=moved)
    goal = np.array([moved[0], moved[1], target[2]])
    assert len(other) == len(steps)
    for (_, _, o2, r, te, tr, info), (_, _, p2, pr, pte, ptr, pinfo) in zip(steps, other):
        np.testing.assert_array_equal(p2["desired_goal"], goal)
        np.testing.assert_array_equal(p2["achieved_goal"], o2["achieved_goal"])
        assert u.compute_reward(o2["achieved_goal"], goal, info) == pr
        assert u.compute_terminated(o2["achieved_goal"], goal, info) == pte
    assert steps[-1][4] and not other[-1][4], "success at the real target only"
    relabelled = u.compute_reward(np.array([s[2]["achieved_goal"] for s in steps]), np.tile(goal, (len(steps), 1)),
                                  np.array([s[6] for s in steps]))
    assert relabelled.sum() < np.sum([s[3] for s in steps]) - shaping.SUCCESS_BONUS / 2
    other_env.close()


def test_relabelled_to_where_the_object_lies_is_success(egg_episode):
    """The object's start position as the goal: resting there, released, intact = success at once."""
    acts, env, steps = egg_episode
    u = env.unwrapped
    start = steps[0][2]["achieved_goal"].copy()
    start[2] = steps[0][2]["desired_goal"][2]  # the resting height
    other_env, other = replay(GOAL_ID, "egg", 4, acts, target_xy=start[:2])
    (_, _, o2, r, te, tr, info), (_, _, p2, pr, pte, *_) = steps[0], other[0]
    assert pte and len(other) == 1 and other[0][6]["is_success"]
    assert u.compute_terminated(o2["achieved_goal"], start, info) is True
    assert u.compute_reward(o2["achieved_goal"], start, info) == pr
    # the bonus, minus the potential of lying on that goal (5: every stage but lift), which ends there
    assert pr == pytest.approx(shaping.SUCCESS_BONUS - shaping.PHI_MAX, abs=1e-3)
    other_env.close()


# ------------------------------------------------------------------ SB3 HER
def test_her_replay_buffer_with_tqc_learns_a_few_hundred_steps():
    pytest.importorskip("stable_baselines3")
    sb3_contrib = pytest.importorskip("sb3_contrib")
    import torch
    from stable_baselines3 import HerReplayBuffer

    torch.set_num_threads(1)
    env = gym.make(GOAL_ID, object="random", max_episode_steps=100)
    model = sb3_contrib.TQC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                            replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future",
                                                      copy_info_dict=True),
                            learning_starts=100, batch_size=64, buffer_size=2000,
                            policy_kwargs=dict(net_arch=[64, 64]), seed=0, device="cpu")
    model.learn(total_timesteps=300)
    assert model.num_timesteps == 300
    assert model.logger.name_to_value.get("train/n_updates", 200) > 0
    rb = model.replay_buffer
    n = rb.size()
    assert n == 300
    # stored transitions: compute_reward on the stored goals and infos gives the stored rewards
    ag = rb.next_observations["achieved_goal"][:n, 0]
    dg = rb.observations["desired_goal"][:n, 0]
    out = env.unwrapped.compute_reward(ag, dg, rb.infos[:n, 0])
    np.testing.assert_array_equal(out.astype(np.float32), rb.rewards[:n, 0])
    # a relabelled batch (HER asks the env for the rewards of the new goals)
    batch = rb.sample(128, env=model.get_vec_normalize_env())
    assert torch.isfinite(batch.rewards).all() and batch.rewards.shape == (128, 1)
    env.close()


def test_same_interface_as_gymnasium_robotics_goal_env_if_installed():
    core = pytest.importorskip("gymnasium_robotics.core")
    for name in ("compute_reward", "compute_terminated", "compute_truncated"):
        ours = list(inspect.signature(getattr(PickPlaceGoalEnv, name)).parameters)
        theirs = list(inspect.signature(getattr(core.GoalEnv, name)).parameters)
        assert ours == theirs, name
