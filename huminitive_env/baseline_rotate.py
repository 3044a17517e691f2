"""Scripted PID baseline of Huminitive-PickRotatePlace-v0: pick, turn in the grasp, place.

:class:`RotateBaselinePolicy` is :class:`~huminitive_env.baseline.PIDBaselinePolicy` (the Fig. 8
cycle through IK waypoints) with a sixth action, the roller rate command, set by a proportional
feedback law on the measured turn error (observation 61)::

    a_roll = clip(-turn_gain * turn_error, -1, 1)        while grasped and aloft (lift, transport, lower)

and one guard: the transport phase does not hand over to lowering until
``abs(turn_error) < turn_done_rad``. It reads only the observation and returns an action in
the same ``[-1, 1]^6`` space a learned policy uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from huminitive_env.baseline import BaselineConfig, PIDBaselinePolicy

__all__ = ["RotateBaselinePolicy", "RotateConfig", "TURN_ERROR"]

TURN_ERROR = 61
"""Observation index of the turn error [rad] (PickRotatePlaceEnv's table)."""
TURNING = ("lift", "transport", "lower")
"""Phases in which the roll feedback acts (object grasped, off the floor)."""


@dataclass(frozen=True)
class RotateConfig:
    """Turn feedback of the scripted cycle."""

    turn_gain_per_rad: float = 3.0
    """Roll action per rad of turn error [1/rad]: at a = 1 the rollers turn the tomato at about
    2.2 rad/s, so 3/rad closes the error with a time constant of about 0.15 s."""
    turn_done_rad: float = 0.03
    """Transport waits above the target until the turn error is below this [rad]."""
    max_turn_wait_steps: int = 150
    """Give up waiting for the turn after this many steps above the target."""


class RotateBaselinePolicy(PIDBaselinePolicy):
    """The PID baseline with the in-grasp turn; SB3-style ``predict(obs)``, one instance per env."""

    def __init__(self, config: BaselineConfig | None = None, rotate: RotateConfig | None = None, **kwargs):
        self.rotate = rotate or RotateConfig()
        super().__init__(config, **kwargs)

    def reset(self) -> None:
        super().reset()
        self._waited = 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Action for one observation (float32, shape (6,))."""
        err = float(obs[TURN_ERROR])
        phase = self.phase  # the phase this action is computed in
        a = super().act(obs)
        roll = 0.0
        if phase in TURNING:
            roll = float(np.clip(-self.rotate.turn_gain_per_rad * err, -1.0, 1.0))
        return np.concatenate([a, [roll]]).astype(np.float32)

    def _advance(self, obs, goal) -> None:
        before = self.phase
        super()._advance(obs, goal)
        if before == "transport" and self.phase == "lower" \
                and abs(float(obs[TURN_ERROR])) >= self.rotate.turn_done_rad \
                and self._waited < self.rotate.max_turn_wait_steps:
            self.phase = "transport"  # hold above the target until the turn is done
            self._waited += 1
