"""Exploration aid for from-scratch agents: start some episodes from states of the PID baseline's cycle.

A from-scratch agent on Huminitive-PickPlace-v0 must find grasp, lift, transport, place and
release by itself before it sees a single success. :class:`BaselineStartReset` shortens that
search the way Popov et al. (2017, "Data-efficient deep reinforcement learning for dexterous
manipulation") and Salimans and Chen (2018, "Learning Montezuma's Revenge from a single
demonstration") do: with probability ``probability`` a reset runs the PID baseline for a random
number of steps, k ~ U{1, ..., max_start_steps}, and hands the agent that state. Starts late in
the cycle teach the release and the place, earlier ones the carry and the grasp; the other
episodes start at the env's own reset, where the trained policy is evaluated (it acts alone there:
the baseline never acts after ``reset`` returns).

The baseline's steps are real env steps (they pass through every wrapper inside this one, the
``TimeLimit`` too, so a start after k steps leaves 600 - k steps of episode). They are not
transitions the agent learns from, and an honest step count adds them:
:attr:`BaselineStartReset.baseline_env_steps` counts them, and ``info["baseline_start_steps"]`` of
each reset says how many the episode began with (0 for a plain start).
"""

from __future__ import annotations

from typing import Mapping

import gymnasium as gym
import numpy as np

from huminitive_env.baseline import PIDBaselinePolicy

__all__ = ["BaselineStartReset", "DEFAULT_MAX_START_STEPS"]

DEFAULT_MAX_START_STEPS = 400
"""Longest baseline prefix [env steps]: the baseline's cycle takes 310-390 steps (egg and tomato)."""


class BaselineStartReset(gym.Wrapper):
    """With probability ``probability``, start the episode after k ~ U{1..max_start_steps} baseline steps.

    Args:
        env: Huminitive-PickPlace-v0 or Huminitive-PickPlaceGoal-v0 (``control_mode="joint_delta"``),
            with its ``TimeLimit``.
        probability: chance that a reset starts from a baseline state, in [0, 1].
        max_start_steps: longest baseline prefix [env steps], >= 1. A prefix that reaches the end
            of the baseline's episode (success, damage or truncation) is discarded and the episode
            starts plainly.

    The draws come from the wrapper's own generator, seeded from ``reset(seed=...)``, so a seeded
    reset gives the same start bit for bit and the env's own draws are untouched.
    """

    training_only = True
    """``train/train.py`` leaves this wrapper out of the evaluation env (the policy acts alone there)."""

    def __init__(self, env: gym.Env, probability: float = 0.5, max_start_steps: int = DEFAULT_MAX_START_STEPS):
        super().__init__(env)
        probability = float(probability)
        if not 0.0 <= probability <= 1.0:
            raise ValueError(f"probability must be in [0, 1], got {probability!r}")
        if isinstance(max_start_steps, bool) or not isinstance(max_start_steps, (int, np.integer)) or max_start_steps < 1:
            raise ValueError(f"max_start_steps must be an int >= 1 [env steps], got {max_start_steps!r}")
        base = env.unwrapped
        if getattr(base, "control_mode", "joint_delta") != "joint_delta":
            raise ValueError("BaselineStartReset needs control_mode='joint_delta' (the baseline's action space)")
        self.probability = probability
        self.max_start_steps = int(max_start_steps)
        self.baseline = PIDBaselinePolicy(max_joint_delta=getattr(base, "max_joint_delta", 0.04))
        self.baseline_env_steps = 0
        """Env steps the baseline has taken in resets so far [steps] (not agent transitions)."""
        self._rng: np.random.Generator | None = None

    def _flat(self, obs) -> np.ndarray:
        if isinstance(obs, Mapping):
            return self.env.unwrapped.flat_observation(obs)
        return obs

    def reset(self, *, seed=None, options=None):
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(None if seed is None else [int(seed), 0xB5E])
        obs, info = self.env.reset(seed=seed, options=options)
        k = int(self._rng.integers(1, self.max_start_steps + 1)) if self._rng.random() < self.probability else 0
        if k == 0:
            return obs, dict(info, baseline_start_steps=0)
        self.baseline.reset()
        for _ in range(k):
            obs, _, terminated, truncated, info = self.env.step(self.baseline.act(self._flat(obs)))
            self.baseline_env_steps += 1
            if terminated or truncated:  # the cycle ended inside the prefix: start plainly instead
                obs, info = self.env.reset(options=options)
                return obs, dict(info, baseline_start_steps=0)
        return obs, dict(info, baseline_start_steps=k)
