"""Huminitive-PickRotatePlace-v0: pick, turn the object in the grasp, place (paper section 3)."""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from huminitive_env.envs.pick_place import OBS_LAYOUT as PICKPLACE_OBS_LAYOUT
from huminitive_env.envs.pick_place import REWARD_TERMS as PICKPLACE_REWARD_TERMS
from huminitive_env.envs import shaping
from huminitive_env.envs.pick_place import PickPlaceEnv
from huminitive_env.kinematics import DHTable
from huminitive_env.params import RollerParams
from huminitive_env.pickplace_sim import PickPlaceSim
from huminitive_env.scene_builder import GRIPPER_PREFIX

__all__ = ["PickRotatePlaceEnv", "OBS_LAYOUT", "REWARD_TERMS", "turn_about_axis", "wrap_angle"]

OBS_LAYOUT: tuple[tuple[str, int, str], ...] = PICKPLACE_OBS_LAYOUT + (
    ("turn", 1, "rad"),
    ("target_turn", 1, "rad"),
    ("turn_error", 1, "rad"),
    ("roller_angle", 2, "rad"),
    ("roller_rate", 2, "rad/s"),
)
"""Observation order: Huminitive-PickPlace-v0's 59 entries, then the in-grasp rotation's 7."""
N_PICKPLACE_OBS = sum(n for _, n, _ in PICKPLACE_OBS_LAYOUT)

REWARD_TERMS = PICKPLACE_REWARD_TERMS + ("turn",)
TURN_WEIGHT = 1.0
"""Largest value of the turn potential [-]; the task's PHI_MAX is v0's plus this."""
TURN_SCALE_RAD = 0.3
"""The turn potential is half its weight at this turn error [rad]."""
PHI_MAX = shaping.PHI_MAX + TURN_WEIGHT

TURN_TOLERANCE_RAD = 0.1
"""Success needs the turn within this of the target [rad] (5.7 deg)."""
TARGET_TURN_RANGE_RAD = math.pi / 2
"""The target turn is drawn from U(-this, +this) [rad]."""


def wrap_angle(x: float) -> float:
    """``x`` wrapped into [-pi, pi) [rad]."""
    return (x + math.pi) % (2.0 * math.pi) - math.pi


def turn_about_axis(quat: np.ndarray, quat0: np.ndarray, axis: np.ndarray) -> float:
    """Twist angle about the unit ``axis`` (world) of the rotation from ``quat0`` to ``quat``
    (both w, x, y, z, world frame) [rad, in (-pi, pi]].

    Swing-twist decomposition of ``q = quat * quat0^-1``: twist = 2 atan2(q_vec . axis, q_w). For
    an ``axis`` perpendicular to the vertical, yawing the whole hand adds no twist: the twist of
    ``Rz(psi) R_axis0(theta)`` about ``Rz(psi) axis0`` is exactly theta.
    """
    inv = np.empty(4)
    mujoco.mju_negQuat(inv, np.asarray(quat0, dtype=np.float64))
    q = np.empty(4)
    mujoco.mju_mulQuat(q, np.asarray(quat, dtype=np.float64), inv)
    if q[0] < 0.0:
        q = -q
    return 2.0 * math.atan2(float(q[1] * axis[0] + q[2] * axis[1] + q[3] * axis[2]), float(q[0]))


class PickRotatePlaceEnv(PickPlaceEnv):
    r"""## Description

    Huminitive-PickPlace-v0's arm, objects and cycle with the in-grasp rotation variant of the
    Huminitive gripper (paper section 3: planetary gears in two of the three fingers turn a
    grasped object without letting go; `scene_builder.build_pickplace_spec(...,
    rolling_fingertips=True)`). Fingers 1 and 2 carry rollers driven by rate-commanded position
    servos; finger 3 keeps its plain pad. The grasp axis G is the horizontal line from the grasp
    centre through finger 3's pad; the rollers push the object up and down at +-60 deg from it,
    a pure couple about G, so the object turns about G through the pads' friction (eq. 6 and the
    contacts), pivoting on finger 3.

    The task: pick the object, turn it about G by the episode's target angle, place it on the
    target and release it. The arm has no wrist roll, so the grasp axis at the pick is set by
    the arm's yaw there: the object is laid with its long axis (the egg's; the tomato is a
    sphere) along that grasp axis, so turning it in the grasp rolls it about that axis and it
    can be put down at any turn.

    The turn is the twist about the current grasp axis of the object's rotation since reset
    (`turn_about_axis`); yawing the arm adds none. Physics and steps as v0 (2 ms, `dt` = 20 ms).

    ## Action Space

    `Box(-1, 1, (6,), float32)`, scaled inside:

    | index | control_mode="joint_delta" (default) | control_mode="torque" |
    |---|---|---|
    | 0-3 | change of the PID joint target: a * `max_joint_delta` [rad] per step (yaw, shoulder, elbow, wrist) | joint torque a * 50 [N m] |
    | 4 | grip force per finger: -1 -> -2 N (open) ... +1 -> +5 N (close), linear | same |
    | 5 | roller rate command: a * `RollerParams.max_rate_rad_s` (10) [rad/s], + turns the object + about G | same |

    ## Observation Space

    `Box(-inf, inf, (66,), float32)`:

    | index | observation | unit |
    |---|---|---|
    | 0-3 | joint angles (yaw, shoulder, elbow, wrist) | rad |
    | 4-7 | joint velocities | rad/s |
    | 8-11 | PID joint targets (torque mode: the joint angles) | rad |
    | 12-14 | finger closing travel (0 = open) | m |
    | 15-17 | finger closing velocity | m/s |
    | 18-20 | pad deflection relative to its finger, + towards the object | m |
    | 21-23 | pad deflection velocity | m/s |
    | 24-26 | pad normal contact force (fingers 1, 2: through their rollers) | N |
    | 27-29 | object position (world) | m |
    | 30-33 | object orientation quaternion (w, x, y, z) | - |
    | 34-36 | object linear velocity (world) | m/s |
    | 37-39 | object angular velocity (in the object's own body frame, as MuJoCo's free joint) | rad/s |
    | 40-42 | target position (world, on the floor) | m |
    | 43-45 | object-to-target vector (target - object) | m |
    | 46-48 | tool point (grasp centre) position | m |
    | 49-51 | tool-to-object vector (object - tool) | m |
    | 52 | object id: 0 egg, 1 tomato | - |
    | 53-55 | pad shear along the approach axis, + towards the fingertips | m |
    | 56-58 | pad shear velocity | m/s |
    | 59 | turn: the object's rotation since reset about the grasp axis G, in (-pi, pi] | rad |
    | 60 | target turn | rad |
    | 61 | turn error: turn - target turn, wrapped to [-pi, pi) | rad |
    | 62-63 | roller angles (fingers 1, 2), + turns the object + about G | rad |
    | 64-65 | roller rates (fingers 1, 2) | rad/s |

    ## Rewards

    v0's terms (see `PickPlaceEnv`: the task's reward plus potential-based shaping over the
    stages, gamma Phi(s') - Phi(s) with Phi = 0 once terminated), each in `info` as
    `reward_<term>`, summing to the reward, plus one more shaped stage:

    | term | value per step |
    |---|---|
    | reach | as v0 |
    | grasp | as v0 |
    | lift | as v0 |
    | transport | as v0 |
    | place | as v0 |
    | success | 50 on the step the task succeeds (v0's success and the turn within 0.1 rad) |
    | force | as v0 |
    | damage | as v0 (-100) |
    | energy | as v0 (arm joints only) |
    | turn | shaping of Phi = 0.3 / (0.3 + abs(turn error)) [turn error in rad] while held (grasped or placed), else 0 |

    The potentials add up to at most 6; the success bonus (50) covers any episode that succeeds
    within `shaping.guaranteed_horizon(gamma, phi_max=6)` steps (735 at gamma = 0.99).

    Sparse (`reward="sparse"`): success = 1 on success, damage = -1 on damage, other terms 0.

    ## Starting State

    As v0 (object and target positions drawn from the environment's seeded generator), except
    the object's heading: its long axis lies along the grasp axis the hand has when pointing
    down over it. The target turn is drawn from U(-pi/2, pi/2) after v0's draws.

    ## Episode End

    Terminated: success (v0's: the object rests within 2 cm of the target, released, intact;
    and the turn error is below 0.1 rad), or damage. Truncated: after 600 steps (12 s).

    `info` holds v0's entries plus `turn` [rad], `target_turn` [rad] and `turn_error` [rad].

    ## Arguments

    | keyword | default | meaning |
    |---|---|---|
    | rollers | None | RollerParams of the roller servos (None: the defaults) |
    | turn_tolerance | 0.1 | success tolerance on the turn error [rad] |

    and every keyword of Huminitive-PickPlace-v0 (`PickPlaceEnv`).

    ## Version History

    * v0: initial release (MuJoCo 4.0).
    * v0, dense reward revised with v0's (pre-release, the id kept): the turn term was paid per
      step while grasped (holding at the right angle paid up to 1 per step); it is now a shaped
      stage like v0's, success pays 50 and damage costs 100.
    """

    reward_terms = REWARD_TERMS

    def __init__(self, rollers: RollerParams | None = None, turn_tolerance: float = TURN_TOLERANCE_RAD,
                 **kwargs: Any):
        if rollers is not None and not isinstance(rollers, RollerParams):
            raise ValueError(f"rollers must be a RollerParams or None, got {rollers!r}")
        if isinstance(turn_tolerance, bool) or not isinstance(turn_tolerance, (int, float)) \
                or not (math.isfinite(turn_tolerance) and 0 < turn_tolerance < math.pi):
            raise ValueError(f"turn_tolerance must be a number in (0, pi) [rad], got {turn_tolerance!r}")
        self.rollers = rollers if rollers is not None else RollerParams()
        self.turn_tolerance = float(turn_tolerance)
        self._target_turn = 0.0
        self._quat0 = np.array([1.0, 0.0, 0.0, 0.0])
        self._turn = 0.0
        super().__init__(**kwargs)
        self._kwargs.update(rollers=rollers, turn_tolerance=turn_tolerance)
        n_obs = sum(n for _, n, _ in OBS_LAYOUT)
        self.observation_space = spaces.Box(-np.inf, np.inf, (n_obs,), np.float32)
        m = self.model
        self._roll_lo, self._roll_hi = m.actuator_ctrlrange[self._grip.roll_actuators[0]]
        self._grasp_axis_yaw0 = self._grasp_axis_yaw_pointing_down()
        self._update_turn()

    # ------------------------------------------------------------------ construction hooks
    def _make_sim(self, objects, **kwargs) -> PickPlaceSim:
        return PickPlaceSim(objects, rolling_fingertips=self.rollers, **kwargs)

    def _set_action_space(self):
        self.action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        return self.action_space

    def _grasp_axis_yaw_pointing_down(self) -> float:
        """Heading of the grasp axis [rad] relative to the arm's yaw, with the hand pointing down
        (from the model's kinematics, in a scratch MjData)."""
        m = self.model
        d = mujoco.MjData(m)
        dh = DHTable.from_model(m, site=f"{GRIPPER_PREFIX}grasp_center")
        q = dh.inverse(np.array([0.40, 0.0, 0.10]), -math.pi / 2)
        d.qpos[self._arm.qpos_adr] = q
        mujoco.mj_kinematics(m, d)
        g = self._grip.grasp_axis(d)
        return math.atan2(g[1], g[0]) - float(q[0])

    # ------------------------------------------------------------------ reset / step
    def reset_model(self):
        super().reset_model()
        sim, d, rng = self.sim, self.data, self.np_random
        qa = sim.object_qadr
        x, y = d.qpos[qa:qa + 2].tolist()
        heading = math.atan2(y, x) + self._grasp_axis_yaw0  # long axis (body x) along the grasp axis
        d.qpos[qa + 3:qa + 7] = [math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2)]
        mujoco.mj_forward(self.model, d)
        self._quat0 = d.qpos[qa + 3:qa + 7].copy()
        self._target_turn = float(rng.uniform(-TARGET_TURN_RANGE_RAD, TARGET_TURN_RANGE_RAD))
        self._observe_now()
        return self._get_obs()

    def _apply_extra_action(self, extra: np.ndarray) -> None:
        """Action 5, the roller rate command (checked and clipped by PickPlaceEnv.step)."""
        self.data.ctrl[self._grip.roll_actuators] = extra[0] * self._roll_hi

    # ------------------------------------------------------------------ task quantities
    def _update_turn(self) -> None:
        """The turn about the grasp axis at the current kinematics (xpos, xquat)."""
        d, sim = self.data, self.sim
        self._turn = turn_about_axis(d.xquat[sim.object_body], self._quat0, self._grip.grasp_axis(d))

    def _task_dict(self, *args) -> dict:
        task = super()._task_dict(*args)
        self._update_turn()
        err = wrap_angle(self._turn - self._target_turn)
        task.update(turn=self._turn, target_turn=self._target_turn, turn_error=err)
        task["success"] = task["success"] and abs(err) < self.turn_tolerance
        return task

    def _potentials(self, task: dict) -> dict:
        phi = super()._potentials(task)
        held = (task["grasped"] | task["placed"]) * 1.0
        phi["turn"] = TURN_WEIGHT * held * shaping.closeness(abs(task["turn_error"]), TURN_SCALE_RAD)
        return phi

    def _info(self, terms: dict, task: dict, success: bool) -> dict[str, Any]:
        info = super()._info(terms, task, success)
        info.update(turn=task["turn"], target_turn=task["target_turn"], turn_error=task["turn_error"])
        return info

    def _get_obs(self) -> np.ndarray:
        base = super()._get_obs()
        d, g = self.data, self._grip
        self._update_turn()  # callers ran the kinematics of the current qpos (step, reset, restore)
        extra = np.concatenate([[self._turn, self._target_turn, wrap_angle(self._turn - self._target_turn)],
                                d.qpos[g.roller_qadr], d.qvel[g.roller_dofs]])
        return np.concatenate([base, extra.astype(np.float32)])

    # ------------------------------------------------------------------ pickling
    def _physics_state(self) -> dict:
        s = super()._physics_state()
        s["turn_task"] = (self._target_turn, self._quat0.copy())
        return s

    def _restore_physics(self, s: dict) -> None:
        self._target_turn, q0 = s["turn_task"]
        self._quat0 = q0.copy()
        super()._restore_physics(s)
