"""Exploration aid for from-scratch agents: start some episodes from states of the PID baseline's cycle.

A from-scratch agent on Huminitive-PickPlace-v0 must find grasp, lift, transport, place and
release by itself before it sees a single success. :class:`BaselineStartReset` shortens that
search the way Popov et al. (2017, "Data-efficient deep reinforcement learning for dexterous
manipulation") and Salimans and Chen (2018, "Learning Montezuma's Revenge from a single
demonstration") do: with probability ``probability`` a reset runs the PID baseline into one of
its phases, drawn uniformly from ``phases``, plus m ~ U{0..max_offset_steps} further steps while
that phase lasts, and hands the agent that state. Starts late in the cycle teach the release and
the place, earlier ones the carry and the grasp; the other episodes start at the env's own reset,
where the trained policy is evaluated (it acts alone there: the baseline never acts after
``reset`` returns).

Drawing the phase, not the time, matters: once the baseline enters its release phase the task
succeeds within 1-2 env steps of a ~330-step cycle, so starts uniform in time almost never hand
the agent the one state where opening the hand succeeds (measured: three PPO seeds, 130k steps
each, 0 successes in training).

The baseline's steps are real env steps (they pass through every wrapper inside this one, the
``TimeLimit`` too, so a start after k steps leaves 600 - k steps of episode). They are not
transitions the agent learns from, and an honest step count adds them:
:attr:`BaselineStartReset.baseline_env_steps` counts them, and ``info["baseline_start_steps"]`` and
``info["baseline_start_phase"]`` of each reset say how the episode began (0 and "" for a plain
start; ``info["baseline_start_discarded"]`` is True when a drawn prefix ended the baseline's
episode and the episode started plainly instead). The env's own episode statistics
(``cycle_time``, ``joint_energy``) count from its reset, so after a baseline start they include
the prefix.

Under rl-baselines3-zoo the wrapper sits outside the zoo's ``Monitor`` and in the zoo's
evaluation env too, so the zoo's episode lengths, returns and evaluation include baseline
starts; ``train/train.py`` puts ``Monitor`` outermost and leaves the wrapper out of evaluation.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import gymnasium as gym
import numpy as np

from huminitive_env.baseline import PHASES, PIDBaselinePolicy

__all__ = ["BaselineStartReset", "START_PHASES"]

START_PHASES = ("descend", "grasp", "lift", "transport", "lower", "release")
"""The baseline phases an episode may start in by default (its approach is the env's own start)."""
STARTABLE_PHASES = ("approach",) + START_PHASES
"""Phases a start may be drawn in: the baseline's retract comes after the task's success."""


class BaselineStartReset(gym.Wrapper):
    """With probability ``probability``, start the episode inside a baseline phase drawn from ``phases``.

    Args:
        env: Huminitive-PickPlace-v0 or Huminitive-PickPlaceGoal-v0 (``control_mode="joint_delta"``),
            with its ``TimeLimit`` and no wrapper that changes its observation or action space.
        probability: chance that a reset starts from a baseline state, in [0, 1] [-].
        phases: baseline phases to start in (of :data:`STARTABLE_PHASES`), each drawn with equal
            chance.
        max_offset_steps: the start is m ~ U{0..max_offset_steps} steps into the phase (fewer if
            the phase ends sooner; always 0 for ``release``, which the baseline finishes in 1-2
            steps) [env steps], >= 0.

    A prefix that ends the baseline's episode (success, damage or truncation) is discarded and the
    episode starts plainly. The draws come from the wrapper's own generator, seeded from
    ``reset(seed=...)``, so a seeded reset gives the same start bit for bit and the env's own
    draws are untouched.
    """

    training_only = True
    """``train/train.py`` leaves this wrapper out of the evaluation env (the policy acts alone there)."""

    def __init__(self, env: gym.Env, probability: float = 0.75, phases: Sequence[str] = START_PHASES,
                 max_offset_steps: int = 40):
        super().__init__(env)
        probability = float(probability)
        if not 0.0 <= probability <= 1.0:
            raise ValueError(f"probability must be in [0, 1], got {probability!r}")
        phases = tuple(phases)
        if not phases or any(p not in STARTABLE_PHASES for p in phases):
            raise ValueError(f"phases must name baseline phases of {STARTABLE_PHASES}, got {phases!r}")
        if isinstance(max_offset_steps, bool) or not isinstance(max_offset_steps, (int, np.integer)) \
                or max_offset_steps < 0:
            raise ValueError(f"max_offset_steps must be an int >= 0 [env steps], got {max_offset_steps!r}")
        base = env.unwrapped
        if getattr(base, "control_mode", "joint_delta") != "joint_delta":
            raise ValueError("BaselineStartReset needs control_mode='joint_delta' (the baseline's action space)")
        if env.action_space != base.action_space or env.observation_space != base.observation_space:
            raise ValueError("BaselineStartReset drives the env with the baseline's actions and reads its observation: "
                             "put it before wrappers that change the action or observation space")
        self._max_prefix_steps = getattr(env.spec, "max_episode_steps", None)  # env.spec may be None
        if not self._max_prefix_steps:
            raise ValueError("BaselineStartReset needs an env with a time limit (gym.make's max_episode_steps): "
                             "the baseline's grasp and release phases wait without one")
        self.probability = probability
        self.phases = phases
        self.max_offset_steps = int(max_offset_steps)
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
        plain = dict(baseline_start_steps=0, baseline_start_phase="", baseline_start_discarded=False)
        if self._rng.random() >= self.probability:
            return obs, dict(info, **plain)
        phase = self.phases[int(self._rng.integers(len(self.phases)))]
        offset = int(self._rng.integers(self.max_offset_steps + 1))
        if phase == "release":  # the baseline's release succeeds within 1-2 steps: start at its first
            offset = 0
        target = PHASES.index(phase)
        self.baseline.reset()
        k = 0
        while True:
            now = PHASES.index(self.baseline.phase)
            if now > target or (now == target and offset == 0):
                break
            offset -= now == target
            obs, _, terminated, truncated, info = self.env.step(self.baseline.act(self._flat(obs)))
            k += 1
            self.baseline_env_steps += 1
            if terminated or truncated or k > self._max_prefix_steps:  # the cycle ended inside the prefix
                obs, info = self.env.reset(options=options)
                return obs, dict(info, **{**plain, "baseline_start_discarded": True})
        return obs, dict(info, baseline_start_steps=k, baseline_start_phase=self.baseline.phase,
                         baseline_start_discarded=False)
