"""A training reward for the cycle-time objective (the comparison still uses the env's success).

Why not the environment's dense reward: when the shipped residual policy was trained, that
reward's per-step terms (reach, grasp, lift, transport, place: up to 4.5 per step while carrying)
outweighed the one-off success bonus (10) that ends the episode, so a return-maximising agent was
paid to *delay* success. The env's dense reward is now potential-based shaping whose best return
is the finished task (:mod:`huminitive_env.envs.shaping`); this wrapper stays the residual
policy's objective, the cycle time relative to the baseline's phases. It replaces the reward with

| term | value |
|---|---|
| time | ``-time_penalty`` every step |
| phase | ``+phase_bonus`` each time the baseline's cycle advances a phase (needs :class:`ResidualBaselineWrapper` inside; the phases are monotone, so the sum over an episode is fixed and only *when* they are earned changes) |
| success | ``+success_bonus`` on the step the env reports ``is_success`` |
| damage | ``-damage_penalty`` on the step the egg cracks or the tomato bruises |
| force | ``-force_weight * max(0, largest pad force - 3 N)`` per N (the env's force term) |
| energy | ``-energy_weight * joint work this step`` [J] |
| waypoint | ``waypoint_weight * (gamma * phi' - phi)``, ``phi = -distance`` from the tool to the baseline's current waypoint [m] (potential-based shaping, Ng et al. 1999: it does not change the optimal policy; it pays for closing the PID's lag and gravity sag sooner) |

Each term is reported in ``info`` as ``train_reward_<term>``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

__all__ = ["CycleTimeReward"]

PAD_FORCE = slice(24, 27)
SAFE_PAD_FORCE_N = 3.0


class CycleTimeReward(gym.Wrapper):
    def __init__(self, env: gym.Env, time_penalty: float = 0.02, phase_bonus: float = 1.0,
                 success_bonus: float = 10.0, damage_penalty: float = 20.0, force_weight: float = 0.1,
                 energy_weight: float = 0.01, waypoint_weight: float = 0.0, gamma: float = 0.99):
        super().__init__(env)
        self.w = dict(time=float(time_penalty), phase=float(phase_bonus), success=float(success_bonus),
                      damage=float(damage_penalty), force=float(force_weight), energy=float(energy_weight),
                      waypoint=float(waypoint_weight))
        self.gamma = float(gamma)
        for k, v in self.w.items():
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"CycleTimeReward weight {k} must be finite and >= 0, got {v!r}")
        self._phase = 0
        self._phi = 0.0
        self._energy = 0.0
        self._damaged = False

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._phase = int(info.get("baseline_phase_index", 0))
        self._phi = -float(info.get("waypoint_distance", 0.0))
        self._energy = float(info.get("joint_energy", 0.0))
        self._damaged = False
        return obs, info

    def step(self, action):
        obs, _, terminated, truncated, info = self.env.step(action)
        w = self.w
        phase = int(info.get("baseline_phase_index", self._phase))
        damaged = bool(info.get("object_broken") or info.get("object_bruised"))
        energy = float(info.get("joint_energy", self._energy))
        pad_max = float(np.max(np.asarray(obs)[PAD_FORCE]))
        phi = 0.0 if (terminated or truncated) else -float(info.get("waypoint_distance", 0.0))
        terms = {
            "time": -w["time"],
            "phase": w["phase"] * max(0, phase - self._phase),
            "success": w["success"] if info.get("is_success") else 0.0,
            "damage": -w["damage"] if damaged and not self._damaged else 0.0,
            "force": -w["force"] * max(0.0, pad_max - SAFE_PAD_FORCE_N),
            "energy": -w["energy"] * (energy - self._energy),
            "waypoint": w["waypoint"] * (self.gamma * phi - self._phi),
        }
        self._phi = phi
        self._phase, self._damaged, self._energy = phase, damaged, energy
        info = dict(info, **{f"train_reward_{k}": v for k, v in terms.items()})
        return obs, float(sum(terms.values())), terminated, truncated, info
