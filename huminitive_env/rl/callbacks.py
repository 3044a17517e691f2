"""Stable-Baselines3 callbacks that rl-baselines3-zoo's ``callback`` hyperparameter can name.

* :class:`InitialActionStd` -- a fresh policy's exploration noise set per action dimension.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

try:
    from stable_baselines3.common.callbacks import BaseCallback
except ImportError as exc:  # SB3 is the train extra
    raise ImportError("huminitive_env.rl.callbacks needs stable-baselines3 (pip install 'huminitive-env[train]')") from exc

__all__ = ["InitialActionStd"]


class InitialActionStd(BaseCallback):
    """Set a fresh Gaussian policy's action std per dimension before its first rollout.

    SB3's ``log_std_init`` gives every action dimension the same std. On the pick-and-place
    env that cannot serve both kinds of action: the joint-target changes can explore with a
    small std (0.1 moves the targets by 4 mrad per step), while opening the hand needs the grip
    action below -0.43 (0 N) where a fresh policy's mean gives 1.5 N. Measured with
    ``eval/exploration_noise.py`` (zero-mean noise, 12 episodes per cell): from starts inside the
    baseline's release phase std 0.22 on all five actions succeeded 0 times, std (0.05 joints,
    0.5 grip) 11 times; from its transport phase std 0.5 on the grip dropped and damaged the
    object 12 times of 12, std 0.1 on the joints with a still grip 0 times.

    Args:
        std: one std per action dimension (> 0) [-, in units of the action space].

    A resumed run (the model has already trained) keeps its learned std.
    """

    def __init__(self, std: Sequence[float], verbose: int = 0):
        super().__init__(verbose)
        std = np.asarray(std, dtype=np.float64)
        if std.ndim != 1 or std.size == 0 or not np.all(np.isfinite(std)) or np.any(std <= 0):
            raise ValueError(f"std must be a list of positive numbers, one per action dimension, got {std.tolist()!r}")
        self.std = std

    def _on_training_start(self) -> None:
        log_std = getattr(self.model.policy, "log_std", None)
        if log_std is None or getattr(self.model.policy, "use_sde", False):
            raise ValueError(f"InitialActionStd needs a Gaussian policy with a log_std parameter "
                             f"({type(self.model.policy).__name__} has none; gSDE and SAC/TQC are not supported)")
        if tuple(log_std.shape) != self.std.shape:
            raise ValueError(f"std has {self.std.size} entries, the action space {tuple(log_std.shape)}")
        if self.model.num_timesteps > 0:  # resumed: keep what was learned
            return
        import torch

        with torch.no_grad():
            log_std.copy_(torch.as_tensor(np.log(self.std), dtype=log_std.dtype))

    def _on_step(self) -> bool:
        return True
