"""BaselineStartReset: episodes that start from a state of the PID baseline's cycle (exploration aid)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import huminitive_env  # noqa: F401
from huminitive_env.baseline import PIDBaselinePolicy
from huminitive_env.rl import BaselineStartReset
from huminitive_env.rl.demo_starts import START_PHASES

ENV_ID = "Huminitive-PickPlace-v0"


def _plain_after(seed: int, k: int, env_id: str = ENV_ID):
    """The state after k baseline steps from a seeded reset, stepped by hand (the independent path)."""
    env = gym.make(env_id, object="random")
    obs, _ = env.reset(seed=seed)
    pol = PIDBaselinePolicy()
    for _ in range(k):
        flat = env.unwrapped.flat_observation(obs) if isinstance(obs, dict) else obs
        obs, *_ = env.step(pol.act(flat))
    return obs


def test_probability_zero_is_the_plain_reset():
    env = BaselineStartReset(gym.make(ENV_ID, object="random"), probability=0.0)
    obs, info = env.reset(seed=3)
    ref, _ = gym.make(ENV_ID, object="random").reset(seed=3)
    assert np.array_equal(obs, ref) and info["baseline_start_steps"] == 0 and env.baseline_env_steps == 0


def test_start_is_the_baseline_state_after_k_steps_bit_for_bit():
    env = BaselineStartReset(gym.make(ENV_ID, object="random"), probability=1.0, phases=("descend",),
                             max_offset_steps=5)
    obs, info = env.reset(seed=5)
    k = info["baseline_start_steps"]
    assert env.baseline_env_steps == k and info["baseline_start_phase"] == "descend"
    # the baseline stepped by hand: the start lies 0..5 steps after it entered its descend phase
    ref_env, pol = gym.make(ENV_ID, object="random"), PIDBaselinePolicy()
    ref, _ = ref_env.reset(seed=5)
    entry = 0
    while pol.phase == "approach":
        ref, *_ = ref_env.step(pol.act(ref))
        entry += 1
    assert entry <= k <= entry + 5, (entry, k)
    assert np.array_equal(obs, _plain_after(5, k))
    # the baseline's steps count against the episode's 600-step limit: the agent has 600 - k left
    n = 0
    while True:
        obs, _, terminated, truncated, _ = env.step(np.zeros(5, np.float32))
        n += 1
        if terminated or truncated:
            break
    assert truncated and not terminated and n == 600 - k


def test_same_seed_same_start_and_every_phase_is_drawn():
    a = BaselineStartReset(gym.make(ENV_ID, object="random"), probability=0.75)
    b = BaselineStartReset(gym.make(ENV_ID, object="random"), probability=0.75)
    ks, phases = [], set()
    for seed in range(40):
        oa, ia = a.reset(seed=seed)
        ob, ib = b.reset(seed=seed)
        assert np.array_equal(oa, ob) and ia["baseline_start_steps"] == ib["baseline_start_steps"]
        ks.append(ia["baseline_start_steps"])
        phases.add(ia["baseline_start_phase"])
    assert phases == {"", *START_PHASES}, phases       # plain starts and every phase
    assert a.baseline_env_steps == sum(ks)


def test_a_release_start_succeeds_when_the_hand_opens_and_fails_when_it_holds():
    """The state handed over in "release" is the one where opening the hand finishes the task."""
    env = BaselineStartReset(gym.make(ENV_ID, object="random"), probability=1.0, phases=("release",))
    for seed in range(4):
        _, info = env.reset(seed=seed)
        assert info["baseline_start_phase"] == "release" and info["potential"] > 4.0
        for grip, should_succeed in ((-1.0, True), (1.0, False)):
            env.reset(seed=seed)
            for _ in range(10):
                _, _, terminated, _, step_info = env.step(np.array([0, 0, 0, 0, grip], np.float32))
                if terminated:
                    break
            assert bool(step_info["is_success"]) is should_succeed, (seed, grip)


def test_goal_env_start_matches_its_flat_twin():
    env = BaselineStartReset(gym.make("Huminitive-PickPlaceGoal-v0", object="random"), probability=1.0,
                             phases=("grasp",))
    obs, info = env.reset(seed=8)
    ref = _plain_after(8, info["baseline_start_steps"], "Huminitive-PickPlaceGoal-v0")
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    for key in obs:
        assert np.array_equal(obs[key], ref[key]), key


@pytest.mark.parametrize("kwargs", [dict(probability=1.5), dict(probability=-0.1), dict(max_offset_steps=-1),
                                    dict(max_offset_steps=2.5), dict(max_offset_steps=True), dict(phases=()),
                                    dict(phases=("hover",)), dict(phases=("done",))])
def test_impossible_parameters_raise(kwargs):
    with pytest.raises(ValueError):
        BaselineStartReset(gym.make(ENV_ID), **kwargs)


def test_a_prefix_that_ends_the_episode_is_discarded_for_a_plain_start():
    env = BaselineStartReset(gym.make(ENV_ID, object="egg", max_episode_steps=60), probability=1.0, phases=("lower",))
    obs, info = env.reset(seed=0)
    assert info["baseline_start_discarded"] and info["baseline_start_steps"] == 0
    assert env.baseline_env_steps == 60 and info["cycle_time"] == 0.0   # a fresh episode after 60 spent steps
    assert np.allclose(obs[:4], gym.make(ENV_ID).reset(seed=0)[0][:4])  # the arm back at home


def test_wrappers_it_cannot_drive_through_are_refused():
    from huminitive_env.envs.pick_place import PickPlaceEnv
    from huminitive_env.rl import ResidualBaselineWrapper

    with pytest.raises(ValueError, match="before wrappers"):
        BaselineStartReset(ResidualBaselineWrapper(gym.make(ENV_ID)))
    with pytest.raises(ValueError, match="time limit"):
        BaselineStartReset(PickPlaceEnv())
    with pytest.raises(ValueError, match="phases"):
        BaselineStartReset(gym.make(ENV_ID), phases=("retract",))


def test_torque_mode_is_refused():
    with pytest.raises(ValueError, match="joint_delta"):
        BaselineStartReset(gym.make(ENV_ID, control_mode="torque"))


def test_train_py_leaves_the_aid_out_of_the_evaluation_env():
    path = Path(__file__).resolve().parents[1] / "train" / "train.py"
    spec = importlib.util.spec_from_file_location("huminitive_train_script_starts", path)
    train = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(train)
    chain = [{"huminitive_env.rl.BaselineStartReset": {"probability": 1.0}}]
    assert isinstance(train.wrapper_chain(chain)(gym.make(ENV_ID)), BaselineStartReset)
    assert train.wrapper_chain(chain, training=False) is None
