"""Reinforcement-learning helpers for Huminitive-PickPlace-v0 (Stable-Baselines3, rl-baselines3-zoo).

* :class:`ResidualBaselineWrapper` -- the policy acts as a small correction on top of the PID
  baseline (``env_action = baseline + scale * residual``); the baseline's state machine runs
  inside the wrapper, the environment sees its own action space.
* :class:`CycleTimeReward` -- training reward for finishing the cycle sooner (time penalty,
  phase progress, success, damage, pad force, energy); evaluation uses the env's own success.
* :class:`PhysicsRandomization` -- joint friction and pad parameters drawn per episode
  (default +-30 %), the range the robustness evaluation uses; :func:`perturbed_physics`.
* :class:`BaselineStartReset` -- exploration aid for from-scratch agents: some episodes start from
  a state of the baseline's cycle (the baseline never acts once ``reset`` returns).
* :class:`SB3Policy` -- a trained model (+ VecNormalize statistics + its run's wrapper
  config) as a policy on the *unwrapped* environment, for :mod:`huminitive_env.evaluation`.

All wrappers are importable by dotted name, as rl-baselines3-zoo's ``env_wrapper`` needs,
e.g. ``huminitive_env.rl.ResidualBaselineWrapper``.
"""

from huminitive_env.rl.demo_starts import BaselineStartReset
from huminitive_env.rl.physics import PhysicsRandomization, perturbed_physics, scaled_fingers
from huminitive_env.rl.residual import DEFAULT_SCALE, RESIDUAL_FEATURES, ResidualBaselineWrapper, ResidualController
from huminitive_env.rl.reward import CycleTimeReward

__all__ = [
    "BaselineStartReset",
    "ResidualBaselineWrapper",
    "ResidualController",
    "RESIDUAL_FEATURES",
    "DEFAULT_SCALE",
    "CycleTimeReward",
    "PhysicsRandomization",
    "perturbed_physics",
    "scaled_fingers",
    "SB3Policy",
    "load_policy",
]


def __getattr__(name):  # SB3/torch are imported only when a trained policy is loaded
    if name in ("SB3Policy", "load_policy"):
        from huminitive_env.rl import policy

        return getattr(policy, name)
    raise AttributeError(f"module 'huminitive_env.rl' has no attribute {name!r}")
