"""Huminitive-PickPlace-v0: the paper's pick-and-place cycle (Fig. 8) with a soft gripper."""

from __future__ import annotations

import copy
import math
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np
from gymnasium import spaces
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
SAFE_PAD_FORCE_N = 3.0
"""Pad forces above this are penalised by the force term [N]."""
SUCCESS_RADIUS_M = 0.02
REST_SPEED_M_S = 0.01
RELEASED_FORCE_N = 0.01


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
    (`reward="dense"`, default), with d the tool-object distance [m], h the object's height
    above its resting height [m], e the object-target horizontal distance [m], "grasped" =
    at least two pads pressing with more than 0.1 N and the object more than 2 mm above its
    resting height:

    | term | value per step |
    |---|---|
    | reach | 1 if grasped, else 1 - tanh(10 d) |
    | grasp | 0.5 if grasped |
    | lift | grasped * min(h / 0.05, 1) |
    | transport | 2 (1 - tanh(5 e)) if grasped and h > 0.02 |
    | place | 3 if e < 0.02 and the object rests on the floor, intact |
    | success | 10 on the step the task succeeds |
    | force | -0.1 * max(0, largest pad force - 3 N) [per N] |
    | damage | -10 on the step the object cracks or bruises |
    | energy | -0.01 * mechanical joint work this step, sum over joints of abs(tau * qd) dt [J] |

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
    `object`. With `friction_wear` also `operating_time` [s, simulated operating time of the
    joints, accumulated across episodes: reset does not clear it, so a re-seeded reset repeats
    the episode's draws but not the joints' age] and `friction_wear_factor` [-, the law's
    multiplier of the Coulomb friction now in effect].

    ## Arguments

    | keyword | default | meaning |
    |---|---|---|
    | object | "egg" | "egg", "tomato" or "random" |
    | reward | "dense" | "dense" or "sparse" |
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
    | object_params | None | ObjectParams by object name |
    | render_mode | None | "rgb_array" or "human" |
    | width, height | 480, 360 | render size [px] |
    | camera_name | "overview" | camera used by render() |

    ## Version History

    * v0: initial release (MuJoCo 4.0).
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 50}

    def __init__(
        self,
        object: str = "egg",
        reward: str = "dense",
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
        self._kwargs = dict(object=object, reward=reward, control_mode=control_mode, frame_skip=frame_skip,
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
        n_obs = sum(n for _, n, _ in OBS_LAYOUT)
        observation_space = spaces.Box(-np.inf, np.inf, (n_obs,), np.float32)
        # MujocoEnv checks render_fps against dt = timestep * frame_skip before we could.
        self.metadata = dict(type(self).metadata,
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
        self._damage_reported = False
        self._energy_j = 0.0
        self._t0 = float(self.data.time)

    # ------------------------------------------------------------------ reset / step
    def reset_model(self):
        sim, rng = self.sim, self.np_random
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
        return self._get_obs()

    def _observe_now(self) -> None:
        if self._observer is not None:
            self._observer.observe(self.sim.q_target if self.control_mode == "joint_delta" else None)

    def _current_task(self) -> dict:
        return self._task_from_observer() if self._observer is not None else self._task()

    def _get_reset_info(self):
        return self._info(dict.fromkeys(REWARD_TERMS, 0.0), self._current_task(), False)

    def step(self, action):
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
        terms = self._reward_terms(task, new_success, damaged_now and not was_damaged, step_energy)
        reward = sum(terms.values())
        terminated = bool(self._succeeded or damaged_now)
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
        resting = speed < REST_SPEED_M_S and abs(height) < 0.005
        return {
            "height": height,
            "placement_error": err,
            "tool_distance": tool_distance,
            "grasped": n_pressing >= 2 and height > 0.002,
            "resting": resting,
            "intact": intact,
            "pad_max": pad_max,
            "success": err < SUCCESS_RADIUS_M and resting and pad_max < RELEASED_FORCE_N and intact,
        }

    def _reward_terms(self, task: dict, new_success: bool, damaged: bool, energy_j: float) -> dict:
        terms = dict.fromkeys(REWARD_TERMS, 0.0)
        if self.reward_mode == "sparse":
            terms["success"] = 1.0 if new_success else 0.0
            terms["damage"] = -1.0 if damaged else 0.0
            return terms
        grasped, h, e = task["grasped"], task["height"], task["placement_error"]
        terms["reach"] = 1.0 if grasped else 1.0 - math.tanh(10.0 * task["tool_distance"])
        terms["grasp"] = 0.5 if grasped else 0.0
        terms["lift"] = min(h / 0.05, 1.0) if grasped else 0.0
        terms["transport"] = 2.0 * (1.0 - math.tanh(5.0 * e)) if grasped and h > 0.02 else 0.0
        terms["place"] = 3.0 if (e < SUCCESS_RADIUS_M and task["resting"] and task["intact"]) else 0.0
        terms["success"] = 10.0 if new_success else 0.0
        terms["force"] = -0.1 * max(0.0, task["pad_max"] - SAFE_PAD_FORCE_N)
        terms["damage"] = -10.0 if damaged else 0.0
        terms["energy"] = -0.01 * energy_j
        return terms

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
            object=self.sim.active_object,
        )
        if self.sim.arm.wear is not None:  # the joints age across episodes: only with a wear law
            info.update(operating_time=float(self.sim.operating_time_s),
                        friction_wear_factor=float(self.sim.arm.wear_factor))
        return info

    def _get_obs(self) -> np.ndarray:
        if self._observer is not None:
            return self._observer.obs.astype(np.float32)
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
        return obs.astype(np.float32)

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
                "damage": vars(sim.state).copy(), "episode": (self._succeeded, self._energy_j, self._t0),
                "work": sim.work_j, "rf_applied": sim.gripper.rf_applied.copy(),
                "operating_time_s": sim.arm.operating_time_s,
                "torque_command": sim.torque_command.copy(),
                "identified": copy.deepcopy(sim.identified._act_states) if sim.identified is not None else None}

    def _restore_physics(self, s: dict) -> None:
        sim = self.sim
        sim.set_active_object(s["object"])
        self._index_observation()
        self.model.site_pos[self._target_site] = s["target"]
        mujoco.mj_copyData(self.data, self.model, s["mj"])  # in place: the kernel points at this data
        sim.q_target = s["q_target"]
        for k, v in s["pid"].items():  # in place: the compiled kernel points at these arrays
            if isinstance(v, np.ndarray):
                np.copyto(sim.pid.__dict__[k], v)
            else:
                sim.pid.__dict__[k] = v
        vars(sim.state).update(s["damage"])
        self._succeeded, self._energy_j, self._t0 = s["episode"]
        sim.work_j = s["work"]
        sim.arm.operating_time_s = s.get("operating_time_s", sim.arm.operating_time_s)
        np.copyto(sim.torque_command, s["torque_command"])
        if sim.identified is not None:  # in place: the compiled kernel points at the actuator states' arrays
            sim.identified.set_actuator_states(s["identified"])
        sim.arm.update_wear()
        np.copyto(sim.gripper.rf_applied, s["rf_applied"])  # in place: the kernel writes into it
        self._observe_now()
