"""Huminitive-PickPlace-v0: the paper's pick-and-place cycle (Fig. 8) with a soft gripper."""

from __future__ import annotations

import copy
import functools
import math
import os
import subprocess
import sys
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np
from gymnasium import error, spaces
from gymnasium.envs.mujoco import MujocoEnv

from huminitive_env.arm import ARM_JOINT_NAMES
from huminitive_env.assets_path import assets_dir
from huminitive_env.params import (
    ENV_JOINT_FRICTION,
    OBJECTS,
    ArmParams,
    FingerParams,
    FrictionWear,
    JointFriction,
    ObjectParams,
    PIDGains,
    PinJointFriction,
)
from huminitive_env.envs import shaping
from huminitive_env.envs.shaping import (  # noqa: F401  (re-exported: the task's thresholds)
    RELEASED_FORCE_N,
    REST_SPEED_M_S,
    SAFE_PAD_FORCE_N,
    SUCCESS_RADIUS_M,
)
from huminitive_env.identified_physics import IdentifiedPhysics
from huminitive_env.pickplace_sim import PickPlaceSim

__all__ = ["PickPlaceEnv", "OBS_LAYOUT", "REWARD_TERMS"]

# (name, size, unit) in observation order; the class docstring's table documents each index
# and tests/test_env.py keeps the two in agreement.
OBS_LAYOUT: tuple[tuple[str, int, str], ...] = (
    ("joint_pos", 4, "rad"),
    ("joint_vel", 4, "rad/s"),
    ("joint_target", 4, "rad"),
    ("finger_pos", 3, "m"),
    ("finger_vel", 3, "m/s"),
    ("pad_deflection", 3, "m"),
    ("pad_deflection_vel", 3, "m/s"),
    ("pad_force", 3, "N"),
    ("object_pos", 3, "m"),
    ("object_quat", 4, "-"),
    ("object_linvel", 3, "m/s"),
    ("object_angvel", 3, "rad/s"),
    ("target_pos", 3, "m"),
    ("object_to_target", 3, "m"),
    ("tool_pos", 3, "m"),
    ("tool_to_object", 3, "m"),
    ("object_id", 1, "-"),
    ("pad_shear", 3, "m"),
    ("pad_shear_vel", 3, "m/s"),
)

REWARD_TERMS = ("reach", "grasp", "lift", "transport", "place", "success", "force", "damage", "energy")

GRASP_FORCE_N = 0.1
"""A pad counts as touching the object above this normal force [N]."""
GRASP_HEIGHT_M = 0.002
"""Grasped: the object more than this above its resting height [m] (and two pads pressing)."""


def human_render_unavailable() -> str | None:
    """Why ``render_mode="human"`` cannot open a window here, or None if it can.

    On Linux without ``DISPLAY`` or ``WAYLAND_DISPLAY`` there is no display; otherwise a child
    interpreter opens a hidden GLFW window with a MuJoCo render context, as Gymnasium's viewer
    does (GLFW aborts the process instead of raising when that fails, so it is tried apart).
    The answer is cached per process.
    """
    return _display_missing() or _probe_glfw_window()


def _display_missing() -> str | None:
    """The cheap half of :func:`human_render_unavailable`: no display variable on Linux."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display: neither DISPLAY nor WAYLAND_DISPLAY is set"
    return None


_GLFW_PROBE = """
import sys, glfw, mujoco
if not glfw.init():
    sys.exit("glfw.init() failed")
glfw.window_hint(glfw.VISIBLE, 0)
w = glfw.create_window(32, 32, "probe", None, None)
if not w:
    sys.exit("glfw.create_window() failed")
glfw.make_context_current(w)
mujoco.MjrContext(mujoco.MjModel.from_xml_string("<mujoco/>"), mujoco.mjtFontScale.mjFONTSCALE_150)
glfw.terminate()
"""


@functools.cache
def _probe_glfw_window() -> str | None:
    try:
        proc = subprocess.run([sys.executable, "-c", _GLFW_PROBE], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"the window probe did not run: {exc}"
    if proc.returncode == 0:
        return None
    how = f"signal {-proc.returncode}" if proc.returncode < 0 else f"exit code {proc.returncode}"
    tail = " | ".join(line.strip() for line in proc.stderr.strip().splitlines()[-3:])
    return f"opening a GLFW window failed ({how}): {tail}"


def _checked_object_params(object_params) -> dict[str, ObjectParams]:
    """``object_params`` over the defaults (:data:`~huminitive_env.params.OBJECTS`), checked."""
    if object_params is None:
        return dict(OBJECTS)
    if not isinstance(object_params, Mapping):
        raise ValueError(f"object_params must map object names to ObjectParams, got {type(object_params).__name__}")
    unknown = sorted(set(object_params) - set(OBJECTS), key=str)
    if unknown:
        raise ValueError(f"object_params names unknown objects {unknown}; the objects are {sorted(OBJECTS)}")
    for name, op in object_params.items():
        if not isinstance(op, ObjectParams):
            raise ValueError(f"object_params[{name!r}] must be an ObjectParams, got {type(op).__name__}")
    return {**OBJECTS, **object_params}


class PickPlaceEnv(MujocoEnv):
    r"""## Description

    The Huminitive arm of Khurshid et al. (Table 4: base yaw and three pitch joints, each with
    the paper's Coulomb + viscous + Stribeck joint friction, eqs. 4-5) carries a soft
    three-finger gripper (section 1.4: per-finger mass Mf, pad spring Ks and damper Rd,
    interface friction Rf and F = mu N^m). The task is the paper's cycle (Fig. 8): approach
    the object, grasp it, lift, transport, place it on the target, release, retract. The
    object is a raw egg (60 g, rough; cracks above 25 N of contact force) or a ripe tomato
    (100 g, smooth, compliant at 1500 N/m; bruises beyond 3 mm of indentation).

    Physics runs at 2 ms; one environment step is `frame_skip` (default 10) physics steps, so
    `dt` = 20 ms. The arm's PID (eq. 7, paper gains) runs at every physics step.

    ## Action Space

    `Box(-1, 1, (5,), float32)`, scaled inside:

    | index | control_mode="joint_delta" (default) | control_mode="torque" |
    |---|---|---|
    | 0-3 | change of the PID joint target: a * `max_joint_delta` [rad] per step (yaw, shoulder, elbow, wrist) | joint torque a * 50 [N m] |
    | 4 | grip force per finger: -1 -> -2 N (open) ... +1 -> +5 N (close), linear | same |

    ## Observation Space

    `Box(-inf, inf, (59,), float32)`:

    | index | observation | unit |
    |---|---|---|
    | 0-3 | joint angles (yaw, shoulder, elbow, wrist) | rad |
    | 4-7 | joint velocities | rad/s |
    | 8-11 | PID joint targets (torque mode: the joint angles) | rad |
    | 12-14 | finger closing travel (0 = open) | m |
    | 15-17 | finger closing velocity | m/s |
    | 18-20 | pad deflection relative to its finger, + towards the object | m |
    | 21-23 | pad deflection velocity | m/s |
    | 24-26 | pad normal contact force | N |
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

    ## Rewards

    Each term is reported in `info` as `reward_<term>`; they sum to the reward. Dense
    (`reward="dense"`, default) is the task's reward plus potential-based shaping over its stages
    (Ng, Harada and Russell 1999; `huminitive_env.envs.shaping`): each stage term is
    gamma Phi(s') - Phi(s) of its potential Phi [-], with Phi = 0 once the episode terminates
    (success or damage), so it pays progress, not time spent in a stage, and leaves the optimal
    policy of the discounted task unchanged. d is the tool-object distance [m], e the
    object-target horizontal distance [m], h the object's height above its resting height [m],
    c(x) = 0.05 / (0.05 + x) with x in m, "grasped" = at least two pads pressing with more than
    0.1 N and the object more than 2 mm above its resting height, "placed" = the object down on
    the target (e < 0.02 m, abs(h) < 5 mm), intact, held or not, "held" = grasped or placed:

    | term | value per step |
    |---|---|
    | reach | shaping of Phi = 1 if held, else c(d) |
    | grasp | shaping of Phi = 0.5 if held |
    | lift | shaping of Phi = clip(h / 0.05, 0, 1) (1 - c(e)) if grasped and not placed |
    | transport | shaping of Phi = 2 c(e) if held |
    | place | shaping of Phi = 1.5 if placed |
    | success | 50 on the step the task succeeds |
    | force | -0.1 * max(0, largest pad force - 3 N) [per N] |
    | damage | -100 on the step the object cracks or bruises |
    | energy | -0.01 * mechanical joint work this step, sum over joints of abs(tau * qd) dt [J] |

    The potentials add up to at most 5 (placed on the target); the success bonus is 10 times
    that, the damage penalty twice the bonus. In an episode's undiscounted return the shaping
    adds at most 5 and costs (1 - gamma) Phi per step spent at potential Phi, so a finished task
    outscores holding the object, hovering over the target or never letting go at every episode
    length: any episode that succeeds within `shaping.guaranteed_horizon(gamma)` steps (902 at
    gamma = 0.99) returns more than any episode without success or damage, force and energy costs
    aside. Set `gamma` to the agent's discount.

    Sparse (`reward="sparse"`): success = 1 on success, damage = -1 on damage, other terms 0.

    ## Starting State

    The arm starts at its home keyframe at rest, gripper open. On reset the object is put at
    rest at x ~ U(0.36, 0.46) m, y ~ U(-0.22, -0.10) m with heading ~ U(-pi, pi) (egg) and the
    target at x ~ U(0.36, 0.46) m, y ~ U(0.10, 0.22) m, drawn from the environment's own
    seeded generator only. `object="random"` draws egg or tomato per episode.

    ## Episode End

    Terminated: success (the object rests within 2 cm of the target, released: no pad touching
    it, intact), or damage (egg cracked, tomato bruised). Truncated: after 600 steps (12 s) by
    the registered `max_episode_steps`.

    `info` also holds `is_success`, `object_broken`, `object_bruised`, `peak_contact_force`
    [N, largest contact normal force on the object so far], `placement_error` [m, e],
    `cycle_time` [s since reset], `joint_energy` [J, mechanical joint work so far],
    `potential` [-, the dense reward's total Phi of the current state, 0 once terminated; every
    step's stage terms sum to gamma potential' - potential], `object`. With `friction_wear`
    also `operating_time` [s, simulated operating time of the joints, accumulated across
    episodes: reset does not clear it, so a re-seeded reset repeats the episode's draws but not
    the joints' age] and `friction_wear_factor` [-, the law's
    multiplier of the Coulomb friction now in effect].

    ## Arguments

    | keyword | default | meaning |
    |---|---|---|
    | object | "egg" | "egg", "tomato" or "random" |
    | reward | "dense" | "dense" or "sparse" |
    | gamma | 0.99 | discount of the dense reward's shaping, in (0, 1): set it to the agent's |
    | control_mode | "joint_delta" | "joint_delta" or "torque" |
    | frame_skip | 10 | physics steps per env step |
    | max_joint_delta | 0.04 | joint-target change per step at a = 1 [rad] |
    | joint_friction | ENV_JOINT_FRICTION | one JointFriction for every arm joint (Table 3 shape, 0.5 N m breakaway); with joint_friction_model="load" also a PinJointFriction |
    | joint_friction_model | "constant" | "constant": joint_friction as given; "load": its Coulomb part becomes mu r abs(F_joint), F_joint the force the joint transmits (PinJointFriction: mu 0.095 from the paper's tribometer, pin radius from the link geometry, Stribeck and viscous parts of joint_friction kept) on the joints arm_params leaves out |
    | friction_wear | None | FrictionWear: the joints' Coulomb friction drifts with the operating time (run-in, linear wear per hour) |
    | operating_time_s | 0.0 | operating time the joints have already run at construction [s] |
    | arm_params | None | ArmParams (per-joint friction and PID gains); joints it leaves out get joint_friction and the paper's gains |
    | identified_model | None | a model file written by `huminitive-id fit --out`: its joint friction, structural effects (payload, link mass, armature) and per-step effects (lag, delay, saturation, sensor offset, load-dependent and user effects) act in the simulation (huminitive_env.identified_physics) on the joints it names (any subset, any order; the others keep joint_friction); transmission effects (backlash, elasticity) and joint_friction_model="load" are refused with it |
    | fingers | None | three FingerParams (Ks, Rd, Rf, Mf, mu, m) |
    | object_params | None | ObjectParams by object name ("egg", "tomato"); objects it leaves out keep their defaults |
    | render_mode | None | "rgb_array", "depth_array" or "human" (needs a display: raises without one) |
    | width, height | 480, 360 | render size [px] |
    | camera_name | "overview" | camera used by render(): one of the model's cameras, or None for MuJoCo's free camera |

    ## Version History

    * v0: initial release (MuJoCo 4.0).
    * v0, dense reward revised (pre-release, the id kept): the stage terms reach, grasp, lift,
      transport and place were per-step payments (up to 4.5 per step while carrying, 3 per
      step placed) against a one-off +10 on success, so a return maximiser was paid to hold the
      object and never finish. They are now potential-based shaping (gamma Phi(s') - Phi(s)),
      success pays 50 and damage costs 100; force and energy terms unchanged; new keyword
      `gamma`. Also: stepping before `reset()` raises `ResetNeeded`, stepping or resetting after
      `close()` raises `ClosedEnvironmentError`, `render_mode="human"` without a usable display
      raises instead of aborting in GLFW, an unknown `object_params` key or `camera_name` raises
      naming the valid ones, and `joint_friction_model="load"` resets the joints' friction bound
      with the episode (it kept the previous episode's, so equal seeds gave different rewards).
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 50}
    reward_terms = REWARD_TERMS
    """Names of the reward terms, in the order they are summed (``info["reward_<term>"]``)."""

    def __init__(
        self,
        object: str = "egg",
        reward: str = "dense",
        gamma: float = shaping.DEFAULT_GAMMA,
        control_mode: str = "joint_delta",
        frame_skip: int = 10,
        max_joint_delta: float = 0.04,
        joint_friction: JointFriction = ENV_JOINT_FRICTION,
        joint_friction_model: str = "constant",
        friction_wear: FrictionWear | None = None,
        operating_time_s: float = 0.0,
        arm_params: ArmParams | None = None,
        identified_model: str | None = None,
        fingers: Sequence[FingerParams] | None = None,
        object_params: Mapping[str, ObjectParams] | None = None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        camera_name: str = "overview",
    ):
        if object not in ("egg", "tomato", "random"):
            raise ValueError(f"object must be 'egg', 'tomato' or 'random', got {object!r}")
        if reward not in ("dense", "sparse"):
            raise ValueError(f"reward must be 'dense' or 'sparse', got {reward!r}")
        if control_mode not in ("joint_delta", "torque"):
            raise ValueError(f"control_mode must be 'joint_delta' or 'torque', got {control_mode!r}")
        if not (isinstance(frame_skip, int) and frame_skip >= 1):
            raise ValueError(f"frame_skip must be a positive int, got {frame_skip!r}")
        if isinstance(max_joint_delta, bool) or not isinstance(max_joint_delta, (int, float)) \
                or not (math.isfinite(max_joint_delta) and max_joint_delta > 0):
            raise ValueError(f"max_joint_delta must be a number > 0 [rad], got {max_joint_delta!r}")
        if joint_friction_model not in ("constant", "load"):
            raise ValueError(f"joint_friction_model must be 'constant' or 'load', got {joint_friction_model!r}")
        if not isinstance(joint_friction, (JointFriction, PinJointFriction)):
            raise ValueError(f"joint_friction must be a JointFriction or PinJointFriction, "
                             f"got {type(joint_friction).__name__}")
        if isinstance(joint_friction, PinJointFriction) and joint_friction_model != "load":
            raise ValueError("a PinJointFriction is the load-dependent model: pass joint_friction_model='load'")
        if friction_wear is not None and not isinstance(friction_wear, FrictionWear):
            raise ValueError(f"friction_wear must be a FrictionWear or None, got {type(friction_wear).__name__}")
        self.gamma = shaping.check_gamma(gamma)
        object_params = _checked_object_params(object_params)
        if render_mode == "human":
            why = human_render_unavailable()
            if why is not None:
                raise error.DependencyNotInstalled(
                    f"render_mode='human' needs a display that GLFW can open a window on: {why}. Render "
                    "off-screen instead (render_mode='rgb_array', MUJOCO_GL=egl), run under a virtual display "
                    "(xvfb-run), or pass --no-render to rl_zoo3.enjoy")
        self._kwargs = dict(object=object, reward=reward, gamma=gamma, control_mode=control_mode, frame_skip=frame_skip,
                            max_joint_delta=max_joint_delta, joint_friction=joint_friction, arm_params=arm_params,
                            identified_model=identified_model, joint_friction_model=joint_friction_model,
                            friction_wear=friction_wear, operating_time_s=operating_time_s,
                            fingers=fingers, object_params=object_params, render_mode=render_mode, width=width,
                            height=height, camera_name=camera_name)
        self.object_mode = object
        self.reward_mode = reward
        self.control_mode = control_mode
        self.max_joint_delta = float(max_joint_delta)
        objects = ("egg", "tomato") if object == "random" else (object,)
        identified = None
        if identified_model is not None:
            if arm_params is not None:
                raise ValueError("give either arm_params or identified_model, not both")
            if joint_friction_model != "constant":
                raise ValueError("identified_model sets the friction of its joints itself: joint_friction_model="
                                 f"{joint_friction_model!r} would be ignored there; add a load_friction effect to the "
                                 "model file instead")
            identified = IdentifiedPhysics(identified_model, ARM_JOINT_NAMES)
            arm_params = identified.arm_params()
        # Joints that arm_params leaves out get joint_friction and the paper's PID gains.
        given = arm_params if arm_params is not None else ArmParams()
        if joint_friction_model == "load" and isinstance(joint_friction, JointFriction):
            joint_friction = PinJointFriction.from_joint_friction(joint_friction)
        arm_params = ArmParams(friction={j: given.friction.get(j, joint_friction) for j in ARM_JOINT_NAMES},
                               pid={j: given.pid.get(j, PIDGains()) for j in ARM_JOINT_NAMES})
        unknown = sorted((set(given.friction) | set(given.pid)) - set(ARM_JOINT_NAMES))
        if unknown:
            raise ValueError(f"arm_params names unknown joints {unknown}; the joints are {list(ARM_JOINT_NAMES)}")
        self.sim = self._make_sim(objects, arm_params=arm_params, fingers=fingers, object_params=object_params,
                                  friction_wear=friction_wear, operating_time_s=operating_time_s,
                                  identified=identified)
        self.sim.use_pid = control_mode == "joint_delta"
        cameras = [self.sim.model.camera(i).name for i in range(self.sim.model.ncam)]
        if camera_name is not None and camera_name not in cameras:
            raise ValueError(f"camera_name {camera_name!r} is not a camera of the model; its cameras are {cameras} "
                             "(or None for MuJoCo's free camera)")
        n_obs = sum(n for _, n, _ in OBS_LAYOUT)
        observation_space = spaces.Box(-np.inf, np.inf, (n_obs,), np.float32)
        # MujocoEnv checks render_fps against dt = timestep * frame_skip before we could. Without a
        # display this instance does not offer "human" (Gymnasium's check_env tries every mode).
        modes = [m for m in type(self).metadata["render_modes"] if m != "human" or _display_missing() is None]
        self.metadata = dict(type(self).metadata, render_modes=modes,
                             render_fps=int(round(1.0 / (self.sim.model.opt.timestep * frame_skip))))
        MujocoEnv.__init__(
            self,
            str(assets_dir() / "pickplace" / "scene.xml"),
            frame_skip,
            observation_space=observation_space,
            render_mode=render_mode,
            width=width,
            height=height,
            camera_name=camera_name,
        )
        m = self.model
        # The joints' dry-friction bound lives in the model and follows the state; each episode
        # starts from the compiled model's value (joint_friction_model="load" kept the last one).
        self._frictionloss0 = m.dof_frictionloss.copy()
        self._needs_reset = True
        self._closed = False
        self._arm = self.sim.arm
        self._grip = self.sim.gripper
        self._target_site = m.site("target").id
        self._tool_site = self._grip.grasp_site
        self._joint_lo = m.jnt_range[[m.joint(j).id for j in ARM_JOINT_NAMES], 0].copy()
        self._joint_hi = m.jnt_range[[m.joint(j).id for j in ARM_JOINT_NAMES], 1].copy()
        self._grip_lo, self._grip_hi = m.actuator_ctrlrange[self._grip.actuator]
        self._index_observation()
        self._episode_state()
        self._observe_now()
        self._phi = self._potentials(self._current_task())

    # ------------------------------------------------------------------ MujocoEnv hooks
    def _apply_extra_action(self, extra: np.ndarray) -> None:
        """Entries of a subclass's action beyond this env's five (checked, clipped to [-1, 1]); a hook."""

    def _make_sim(self, objects, **kwargs) -> PickPlaceSim:
        """The physics core (a hook: subclasses build other gripper variants)."""
        return PickPlaceSim(objects, **kwargs)

    def _initialize_simulation(self):
        model, data = self.sim.model, self.sim.data
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        return model, data

    def _set_action_space(self):
        self.action_space = spaces.Box(-1.0, 1.0, (5,), np.float32)
        return self.action_space

    def _episode_state(self):
        self._succeeded = False
        self._energy_j = 0.0
        self._t0 = float(self.data.time)

    # ------------------------------------------------------------------ reset / step
    def reset_model(self):
        sim, rng = self.sim, self.np_random
        np.copyto(self.model.dof_frictionloss, self._frictionloss0)  # in place: the kernel points at it
        sim.reset()
        name = self.object_mode if self.object_mode != "random" else ("egg", "tomato")[int(rng.integers(2))]
        start = [rng.uniform(0.36, 0.46), rng.uniform(-0.22, -0.10)]
        target = [rng.uniform(0.36, 0.46), rng.uniform(0.10, 0.22)]
        yaw = rng.uniform(-np.pi, np.pi)
        park = [o for o in sim.objects if o != name]
        sim.place_object(name, start, yaw, park=park)
        self._index_observation()
        self.model.site_pos[self._target_site, :2] = target
        mujoco.mj_forward(self.model, self.data)
        self._episode_state()
        self._observe_now()
        self._phi = self._potentials(self._current_task())
        self._needs_reset = False
        return self._get_obs()

    def _observe_now(self) -> None:
        if self._observer is not None:
            self._observer.observe(self.sim.q_target if self.control_mode == "joint_delta" else None)

    def _current_task(self) -> dict:
        return self._task_from_observer() if self._observer is not None else self._task()

    def _get_reset_info(self):
        return self._info(dict.fromkeys(self.reward_terms, 0.0), self._current_task(), False)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if self._closed:
            raise error.ClosedEnvironmentError("reset() on a closed environment; make a new one")
        return super().reset(seed=seed, options=options)

    def close(self):
        super().close()
        self._closed = True

    def step(self, action):
        if self._closed:
            raise error.ClosedEnvironmentError("step() on a closed environment; make a new one")
        if self._needs_reset:
            raise error.ResetNeeded("call reset() before step(): the object and target are placed by reset")
        a = np.array(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not all(map(math.isfinite, a.tolist())):
            raise ValueError(f"action must be finite, got {action!r}")
        np.clip(a, -1.0, 1.0, out=a)
        self._apply_extra_action(a[5:])
        sim, d = self.sim, self.data
        if self.control_mode == "joint_delta":
            q = sim.q_target + a[:4] * self.max_joint_delta
            np.clip(q, self._joint_lo, self._joint_hi, out=q)
            sim.q_target = q
        else:
            sim.set_torque_command(a[:4] * self._arm.torque_limit_nm)
        d.ctrl[self._grip.actuator] = self._grip_lo + (a[4] + 1.0) * 0.5 * (self._grip_hi - self._grip_lo)
        st = sim.state
        was_damaged = st.broken or st.bruised
        e0 = sim.work_j
        sim.step(self.frame_skip)
        step_energy = sim.work_j - e0
        self._energy_j += step_energy
        damaged_now = st.broken or st.bruised
        if self._observer is not None:
            self._observer.observe(sim.q_target if self.control_mode == "joint_delta" else None)
            task = self._task_from_observer()
        else:
            # Positions of bodies and sites at the new qpos (mj_step leaves them one substep behind).
            mujoco.mj_kinematics(self.model, d)
            task = self._task()
        success = task["success"]
        new_success = success and not self._succeeded
        self._succeeded = self._succeeded or success
        terminated = bool(self._succeeded or damaged_now)
        phi = self._potentials(task)
        terms = self._reward_terms(task, phi, new_success, damaged_now and not was_damaged, step_energy, terminated)
        self._phi = dict.fromkeys(phi, 0.0) if terminated else phi  # Phi = 0 at terminal states
        reward = float(sum(terms.values()))
        obs = self._get_obs()
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, self._info(terms, task, success)

    # ------------------------------------------------------------------ task quantities
    def _task_from_observer(self) -> dict:
        return self._task_dict(*self._observer.task.tolist())

    def _task(self) -> dict:
        """Every task quantity of the current state, computed once per step [SI units]."""
        d, sim = self.data, self.sim
        obj = d.xpos[sim.object_body].tolist()
        tgt = d.site_xpos[self._target_site].tolist()
        tool = d.site_xpos[self._tool_site].tolist()
        pads = d.sensordata[self._grip.touch_adr].tolist()
        va = sim.object_dofadr
        return self._task_dict(
            obj[2] - sim.object_rest_z,
            math.hypot(obj[0] - tgt[0], obj[1] - tgt[1]),
            math.dist(obj, tool),
            max(pads),
            sum(f > GRASP_FORCE_N for f in pads),
            math.hypot(*d.qvel[va:va + 3].tolist()),
        )

    def _task_dict(self, height: float, err: float, tool_distance: float, pad_max: float, n_pressing: float,
                   speed: float) -> dict:
        """Task predicates from the six task quantities (the C observer's ``TASK_FIELDS``)."""
        intact = not (self.sim.state.broken or self.sim.state.bruised)
        placed = shaping.is_placed(err, height, intact)
        return {
            "height": height,
            "placement_error": err,
            "tool_distance": tool_distance,
            "speed": speed,
            "grasped": n_pressing >= 2 and height > GRASP_HEIGHT_M,
            "resting": speed < REST_SPEED_M_S and abs(height) < shaping.REST_HEIGHT_M,
            "intact": intact,
            "placed": placed,
            "pad_max": pad_max,
            "success": shaping.is_success(placed, speed, pad_max),
        }

    def _potentials(self, task: dict) -> dict:
        """Stage potentials of the state ``task`` describes (:func:`shaping.stage_potentials`) [-]."""
        return shaping.stage_potentials(task["tool_distance"], task["grasped"], task["placed"],
                                        task["placement_error"], task["height"])

    def _reward_terms(self, task: dict, phi: dict, new_success: bool, damaged: bool, energy_j: float,
                      terminal: bool) -> dict:
        """Reward terms of the step into the state ``task`` / ``phi`` describe, in :attr:`reward_terms` order."""
        if self.reward_mode == "sparse":
            terms = dict.fromkeys(self.reward_terms, 0.0)
            terms["success"] = 1.0 if new_success else 0.0
            terms["damage"] = -1.0 if damaged else 0.0
            return terms
        terms = shaping.shaping_terms(self._phi, phi, terminal, self.gamma)
        terms.update(shaping.task_terms(new_success, damaged, task["pad_max"], energy_j))
        return {k: float(terms[k]) for k in self.reward_terms}

    def _info(self, terms: dict, task: dict, success: bool) -> dict[str, Any]:
        st = self.sim.state
        info = {f"reward_{k}": v for k, v in terms.items()}
        info.update(
            is_success=bool(success),
            object_broken=bool(st.broken),
            object_bruised=bool(st.bruised),
            peak_contact_force=float(st.peak_contact_force_n),
            placement_error=task["placement_error"],
            cycle_time=float(self.data.time - self._t0),
            joint_energy=float(self._energy_j),
            potential=float(sum(self._phi.values())),
            object=self.sim.active_object,
        )
        if self.sim.arm.wear is not None:  # the joints age across episodes: only with a wear law
            info.update(operating_time=float(self.sim.operating_time_s),
                        friction_wear_factor=float(self.sim.arm.wear_factor))
        return info

    def _get_obs(self) -> np.ndarray:
        return self._flat_obs64().astype(np.float32)

    def _flat_obs64(self) -> np.ndarray:
        """The observation of the current state in float64 (a buffer the next call overwrites)."""
        if self._observer is not None:
            return self._observer.obs
        d, sim = self.data, self.sim
        obs = self._obs_buf
        obs[self._o_qpos_dst] = d.qpos[self._o_qpos_src]
        obs[self._o_qvel_dst] = d.qvel[self._o_qvel_src]
        obs[8:12] = sim.q_target if self.control_mode == "joint_delta" else obs[0:4]
        obs[24:27] = d.sensordata[self._grip.touch_adr]
        tgt = d.site_xpos[self._target_site]
        tool = d.site_xpos[self._tool_site]
        obs[40:43] = tgt
        obs[43:46] = tgt - obs[27:30]
        obs[46:49] = tool
        obs[49:52] = obs[27:30] - tool
        obs[52] = 0.0 if sim.active_object == "egg" else 1.0
        return obs

    def _index_observation(self) -> None:
        """Gather indices of the qpos/qvel entries in the observation (per active object)."""
        sim, grip, arm = self.sim, self._grip, self._arm
        qa, va = sim.object_qadr, sim.object_dofadr
        self._o_qpos_src = np.concatenate([arm.qpos_adr, grip.finger_qadr, grip.pad_qadr, np.arange(qa, qa + 7),
                                           grip.shear_qadr])
        self._o_qpos_dst = np.concatenate([np.arange(0, 4), np.arange(12, 15), np.arange(18, 21), np.arange(27, 34),
                                           np.arange(53, 56)])
        self._o_qvel_src = np.concatenate([arm.dofs, grip.finger_dofs, grip.pad_dofs, np.arange(va, va + 6),
                                           grip.shear_dofs])
        self._o_qvel_dst = np.concatenate([np.arange(4, 8), np.arange(15, 18), np.arange(21, 24), np.arange(34, 40),
                                           np.arange(56, 59)])
        self._obs_buf = np.zeros(sum(n for _, n, _ in OBS_LAYOUT))
        self._observer = None
        if sim.compiled:
            from huminitive_env.fast_step import Observer

            self._observer = Observer(
                self.model, self.data, qpos_src=self._o_qpos_src, qpos_dst=self._o_qpos_dst,
                qvel_src=self._o_qvel_src, qvel_dst=self._o_qvel_dst, touch_adr=grip.touch_adr,
                target_site=self._target_site, tool_site=self._tool_site, object_body=sim.object_body,
                object_dofadr=sim.object_dofadr, rest_z=sim.object_rest_z,
                object_id=0.0 if sim.active_object == "egg" else 1.0, grasp_force_n=GRASP_FORCE_N,
                n_obs=len(self._obs_buf))

    # ------------------------------------------------------------------ pickling
    def __getstate__(self):
        return {
            "kwargs": self._kwargs,
            "physics": self._physics_state(),
            "rng": self.np_random.bit_generator.state if self._np_random is not None else None,
        }

    def __setstate__(self, state):
        self.__init__(**state["kwargs"])
        if state["rng"] is not None:
            self.np_random.bit_generator.state = state["rng"]
        self._restore_physics(state["physics"])

    def _physics_state(self) -> dict:
        sim = self.sim
        # The whole MjData: sensors and contacts of the last step drive the next step's laws.
        return {"mj": copy.copy(self.data), "q_target": sim.q_target.copy(), "pid": sim.pid.__dict__.copy(),
                "object": sim.active_object, "target": self.model.site_pos[self._target_site].copy(),
                "damage": vars(sim.state).copy(),
                "episode": (self._succeeded, self._energy_j, self._t0, dict(self._phi), self._needs_reset),
                "frictionloss": self.model.dof_frictionloss.copy(), "work": sim.work_j, "rf_applied": sim.gripper.rf_applied.copy(),
                "operating_time_s": sim.arm.operating_time_s,
                "torque_command": sim.torque_command.copy(),
                "identified": copy.deepcopy(sim.identified._act_states) if sim.identified is not None else None}

    def _restore_physics(self, s: dict) -> None:
        sim = self.sim
        sim.set_active_object(s["object"])
        self._index_observation()
        self.model.site_pos[self._target_site] = s["target"]
        mujoco.mj_copyData(self.data, self.model, s["mj"])  # in place: the kernel points at this data
        np.copyto(self.model.dof_frictionloss, s["frictionloss"])
        sim.q_target = s["q_target"]
        for k, v in s["pid"].items():  # in place: the compiled kernel points at these arrays
            if isinstance(v, np.ndarray):
                np.copyto(sim.pid.__dict__[k], v)
            else:
                sim.pid.__dict__[k] = v
        vars(sim.state).update(s["damage"])
        self._succeeded, self._energy_j, self._t0, phi, self._needs_reset = s["episode"]
        self._phi = dict(phi)
        sim.work_j = s["work"]
        sim.arm.operating_time_s = s.get("operating_time_s", sim.arm.operating_time_s)
        np.copyto(sim.torque_command, s["torque_command"])
        if sim.identified is not None:  # in place: the compiled kernel points at the actuator states' arrays
            sim.identified.set_actuator_states(s["identified"])
        sim.arm.update_wear()
        np.copyto(sim.gripper.rf_applied, s["rf_applied"])  # in place: the kernel writes into it
        self._observe_now()
