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
    env = BaselineStartReset(gym.make(ENV_ID, object="random"), probability=1.0, max_start_steps=60)
    obs, info = env.reset(seed=5)
    k = info["baseline_start_steps"]
    assert 1 <= k <= 60 and env.baseline_env_steps == k
    assert np.array_equal(obs, _plain_after(5, k))
    # the baseline's steps count against the episode's 600-step limit: the agent has 600 - k left
    n = 0
    while True:
        obs, _, terminated, truncated, _ = env.step(np.zeros(5, np.float32))
        n += 1
        if terminated or truncated:
            break
    assert truncated and not terminated and n == 600 - k


def test_same_seed_same_start_and_the_draws_cover_the_cycle():
    a = BaselineStartReset(gym.make(ENV_ID, object="random"), probability=0.5)
    b = BaselineStartReset(gym.make(ENV_ID, object="random"), probability=0.5)
    ks = []
    for seed in range(12):
        oa, ia = a.reset(seed=seed)
        ob, ib = b.reset(seed=seed)
        assert np.array_equal(oa, ob) and ia["baseline_start_steps"] == ib["baseline_start_steps"]
        ks.append(ia["baseline_start_steps"])
    assert 0 in ks and any(k > 0 for k in ks), ks          # both kinds of start at p = 0.5
    assert a.baseline_env_steps == sum(ks)
    # a late start begins further along the task: the dense reward's potential has risen by more
    # than the reach term can give (the object is held, lifted or on its way)
    late = BaselineStartReset(gym.make(ENV_ID, object="egg"), probability=1.0, max_start_steps=300)
    plain = gym.make(ENV_ID, object="egg")
    for seed in range(40):
        _, info = late.reset(seed=seed)
        if info["baseline_start_steps"] >= 250:
            break
    assert info["baseline_start_steps"] >= 250
    _, i0 = plain.reset(seed=seed)
    assert info["potential"] > i0["potential"] + 1.0, (info["potential"], i0["potential"])


def test_goal_env_start_matches_its_flat_twin():
    env = BaselineStartReset(gym.make("Huminitive-PickPlaceGoal-v0", object="random"), probability=1.0,
                             max_start_steps=40)
    obs, info = env.reset(seed=8)
    ref = _plain_after(8, info["baseline_start_steps"], "Huminitive-PickPlaceGoal-v0")
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    for key in obs:
        assert np.array_equal(obs[key], ref[key]), key


@pytest.mark.parametrize("kwargs", [dict(probability=1.5), dict(probability=-0.1), dict(max_start_steps=0),
                                    dict(max_start_steps=2.5), dict(max_start_steps=True)])
def test_impossible_parameters_raise(kwargs):
    with pytest.raises(ValueError):
        BaselineStartReset(gym.make(ENV_ID), **kwargs)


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
