"""The dense reward of the pick-and-place tasks: potential-based shaping over the task's stages.

Ng, Harada and Russell (1999, "Policy invariance under reward transformations") show that adding

    F(s, s') = gamma * Phi(s') - Phi(s),        Phi = 0 at terminal states,

to a reward leaves the optimal policies of the discounted problem unchanged, for any potential
``Phi`` of the state. The dense reward here is therefore

    r = success_bonus * [success] - damage_penalty * [damage] + force + energy      (the task)
        + sum over stages i of (gamma * Phi_i(s') - Phi_i(s))                        (shaping)

with one potential per stage of the cycle (reach, grasp, lift, transport, place; the
pick-rotate-place task adds the turn). ``Phi`` is 0 at the terminal states (success, damage),
so an episode's shaping telescopes: in discounted terms it adds exactly ``-Phi(s_0)`` to a
finished episode and ``gamma^T Phi(s_T) - Phi(s_0)`` to one truncated after T steps, whatever
happened in between. Carrying the object is paid only as *progress* towards placing it, never
per step, so holding it does not pay.

In undiscounted terms (the episode return a Monitor shows) the shaping of an episode is
``gamma Phi(s_T) [not terminal] - Phi(s_0) - (1 - gamma) * sum_{t=1}^{T-1} Phi(s_t)``: at most
``PHI_MAX`` whatever the episode length, and every step spent at a potential Phi costs
``(1 - gamma) Phi``. The success bonus is 10 x ``PHI_MAX``, so an episode that succeeds within
:func:`guaranteed_horizon` steps (902 at gamma = 0.99) returns more than any episode of any
length that neither succeeds nor damages the object (up to its own force and energy costs), and
the damage penalty is twice the success bonus.

Every function here works elementwise on Python floats and on numpy arrays alike, with
arithmetic only (+, -, *, /, sqrt, comparisons, min/max): the same numbers give the same bits
in a scalar call and in any batch, which is what lets
:meth:`~huminitive_env.envs.pick_place_goal.PickPlaceGoalEnv.compute_reward` reproduce the
step reward exactly. Units: distances [m], speeds [m/s], forces [N], energy [J], rewards [-].
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "STAGES", "STAGE_WEIGHTS", "PHI_MAX", "SUCCESS_BONUS", "DAMAGE_PENALTY", "DEFAULT_GAMMA",
    "FORCE_WEIGHT", "ENERGY_WEIGHT", "SAFE_PAD_FORCE_N", "SUCCESS_RADIUS_M", "REST_SPEED_M_S",
    "REST_HEIGHT_M", "RELEASED_FORCE_N", "REACH_SCALE_M", "TRANSPORT_SCALE_M", "LIFT_HEIGHT_M",
    "closeness", "is_placed", "is_success", "stage_potentials", "shaping_terms", "task_terms",
    "guaranteed_horizon", "check_gamma",
]

STAGES = ("reach", "grasp", "lift", "transport", "place")
"""The shaped stages of the cycle, in order (each is one term ``reward_<stage>`` in ``info``)."""
STAGE_WEIGHTS = {"reach": 1.0, "grasp": 0.5, "lift": 1.0, "transport": 2.0, "place": 1.5}
"""Largest value of each stage's potential [-]."""
PHI_MAX = 5.0
"""Largest total potential (object placed exactly on the target): reach + grasp + transport + place
(lift is 0 once placed; while grasped the total stays below 3.5)."""
SUCCESS_BONUS = 10.0 * PHI_MAX
"""One-off reward on the step the task succeeds [-] (50)."""
DAMAGE_PENALTY = 2.0 * SUCCESS_BONUS
"""One-off penalty on the step the egg cracks or the tomato bruises [-] (100)."""
DEFAULT_GAMMA = 0.99
"""Discount of the shaping; set the environment's ``gamma`` to the agent's."""
FORCE_WEIGHT = 0.1
"""Penalty per N of the largest pad force above SAFE_PAD_FORCE_N, per step [1/N]."""
ENERGY_WEIGHT = 0.01
"""Penalty per J of mechanical joint work [1/J]."""

SAFE_PAD_FORCE_N = 3.0
"""Pad forces above this are penalised by the force term [N]."""
SUCCESS_RADIUS_M = 0.02
"""Placed: the object's centre within this horizontal distance of the target [m]."""
REST_SPEED_M_S = 0.01
"""Placed: the object slower than this [m/s] ..."""
REST_HEIGHT_M = 0.005
"""... and within this of its resting height [m]."""
RELEASED_FORCE_N = 0.01
"""Released: every pad's normal force below this [N]."""
REACH_SCALE_M = 0.05
"""The reach potential is half its weight at this tool-object distance [m]."""
TRANSPORT_SCALE_M = 0.05
"""The transport potential is half its weight at this object-target distance [m]."""
LIFT_HEIGHT_M = 0.05
"""The lift potential is full at this height above the resting height [m]."""


def closeness(distance, scale):
    """``scale / (scale + distance)``: 1 at distance 0, 1/2 at ``scale``, -> 0 far away [-]."""
    return scale / (scale + distance)


def is_placed(err, height, intact):
    """The object is down on the target, intact: within SUCCESS_RADIUS_M of it and REST_HEIGHT_M of
    its resting height (still held or not, still settling or not).

    ``err`` horizontal object-target distance [m], ``height`` object height above its resting
    height [m], ``intact`` not cracked or bruised.
    """
    return (err < SUCCESS_RADIUS_M) & (abs(height) < REST_HEIGHT_M) & intact


def is_success(placed, speed, pad_max):
    """Success: placed, at rest (``speed`` [m/s] below REST_SPEED_M_S) and released (largest pad
    normal force ``pad_max`` [N] below RELEASED_FORCE_N)."""
    return placed & (speed < REST_SPEED_M_S) & (pad_max < RELEASED_FORCE_N)


def stage_potentials(tool_distance, grasped, placed, err, height) -> dict:
    """Potential of each stage in a (non-terminal) state [-].

    | stage | potential |
    |---|---|
    | reach | 1 if held, else closeness(tool-object distance, 0.05 m) |
    | grasp | 0.5 if held |
    | lift | grasped and not placed: clip(height / 0.05 m, 0, 1) * (1 - closeness(err, 0.05 m)) |
    | transport | 2 closeness(err, 0.05 m) if held |
    | place | 1.5 if placed |

    "held" = grasped or placed. Lift fades as the object nears the target, so lowering it there
    loses almost nothing; placing it is worth more than any carrying.
    """
    held = (grasped | placed) * 1.0
    near = closeness(err, TRANSPORT_SCALE_M)
    lifted = np.clip(height / LIFT_HEIGHT_M, 0.0, 1.0)
    w = STAGE_WEIGHTS
    return {
        "reach": w["reach"] * (held + (1.0 - held) * closeness(tool_distance, REACH_SCALE_M)),
        "grasp": w["grasp"] * held,
        "lift": w["lift"] * (grasped * 1.0) * (1.0 - placed * 1.0) * lifted * (1.0 - near),
        "transport": w["transport"] * held * near,
        "place": w["place"] * (placed * 1.0),
    }


def shaping_terms(phi_prev: dict, phi_next: dict, terminal, gamma: float) -> dict:
    """``gamma * Phi_i(s') - Phi_i(s)`` per stage, with ``Phi(s') = 0`` when ``s'`` is terminal."""
    alive = 1.0 - terminal * 1.0
    return {k: gamma * (phi_next[k] * alive) - phi_prev[k] for k in phi_prev}


def task_terms(success, new_damage, pad_max, energy_j) -> dict:
    """The unshaped task reward: success bonus, damage penalty, force and energy costs."""
    return {
        "success": SUCCESS_BONUS * (success * 1.0),
        "force": -FORCE_WEIGHT * np.maximum(pad_max - SAFE_PAD_FORCE_N, 0.0),
        "damage": -DAMAGE_PENALTY * (new_damage * 1.0),
        "energy": -ENERGY_WEIGHT * energy_j,
    }


def guaranteed_horizon(gamma: float, phi_max: float = PHI_MAX, success_bonus: float = SUCCESS_BONUS) -> float:
    """Largest success step T for which an episode succeeding at step T is guaranteed to return
    more (undiscounted, force and energy costs aside) than any episode of any length without
    success or damage [steps].

    The succeeding episode's shaping is at least ``-Phi_0 - (1 - gamma)(T - 1) phi_max``; any
    other episode's at most ``gamma phi_max - Phi_0``; the bonus must cover the difference.
    """
    return 1.0 + (success_bonus / phi_max - gamma) / (1.0 - gamma)


def check_gamma(gamma) -> float:
    if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not (0.0 < gamma < 1.0):
        raise ValueError(f"gamma must be a number in (0, 1) (the agent's discount), got {gamma!r}")
    return float(gamma)
