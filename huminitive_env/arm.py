"""The Huminitive arm in MuJoCo with the paper's joint friction applied at every physics step.

Each joint carries either the constant-parameter law (:class:`~huminitive_env.params.JointFriction`)
or the load-dependent pin law (:class:`~huminitive_env.params.PinJointFriction`), chosen per joint
in :class:`~huminitive_env.params.ArmParams`; an optional
:class:`~huminitive_env.params.FrictionWear` drifts the Coulomb parts over the accumulated
operating time (:attr:`ArmSim.operating_time_s`).
"""

from __future__ import annotations

import weakref
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

from huminitive_env.assets_path import arm_scene_xml
from huminitive_env.friction import JointFrictionApplier
from huminitive_env.params import ArmParams, FrictionWear, JointFriction, PinJointFriction

__all__ = ["ARM_JOINT_NAMES", "ArmSim", "INTEGRATORS"]

ARM_JOINT_NAMES: tuple[str, ...] = ("yaw", "shoulder", "elbow", "wrist")
"""Joint names of the arm in the MJCF, base to hand (DH joints 1..4)."""

INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}
"""MuJoCo integrators by their MJCF names."""


class ArmSim:
    """A compiled arm model, its data, and the friction applied before each ``mj_step``.

    Args:
        params: per-joint friction and PID gains (default: the paper's, on every joint).
        xml_path: MJCF to load (default: the arm scene). Joints are matched by name.
        joint_names: the friction-carrying, actuated joints (default :data:`ARM_JOINT_NAMES`).
        timestep_s: physics step [s] (default: the MJCF's, 2 ms).
        integrator: one of :data:`INTEGRATORS` (default: the MJCF's, implicitfast).
        model: an already compiled model to use instead of ``xml_path``.
        compiled: run :meth:`step` in the compiled kernel (:mod:`huminitive_env.fast_step`):
            True requires it, False uses the Python path, None (default) uses it when built.
            Both give bit-identical trajectories.
        wear: drift of the Coulomb friction over operating time (None: none). The factor is
            evaluated at the start of every :meth:`step` call from :attr:`operating_time_s`, which
            counts simulated time stepped and is not cleared by :meth:`reset`.
        operating_time_s: operating time the joints have already run [s] (default 0).
    """

    def __init__(
        self,
        params: ArmParams | None = None,
        xml_path: str | Path | None = None,
        joint_names: Sequence[str] = ARM_JOINT_NAMES,
        timestep_s: float | None = None,
        integrator: str | None = None,
        model: mujoco.MjModel | None = None,
        compiled: bool | None = None,
        wear: FrictionWear | None = None,
        operating_time_s: float = 0.0,
    ):
        if wear is not None and not isinstance(wear, FrictionWear):
            raise ValueError(f"wear must be a FrictionWear or None, got {type(wear).__name__}")
        if isinstance(operating_time_s, bool) or not isinstance(operating_time_s, (int, float)) \
                or not (np.isfinite(operating_time_s) and operating_time_s >= 0):
            raise ValueError(f"operating_time_s must be a number >= 0 [s], got {operating_time_s!r}")
        self.wear = wear
        self.operating_time_s = float(operating_time_s)
        """Accumulated simulated operating time of the joints [s] (drives :attr:`wear`)."""
        if model is None:
            path = Path(xml_path) if xml_path is not None else arm_scene_xml()
            if not path.is_file():
                raise FileNotFoundError(f"MJCF file not found: {path}")
            model = mujoco.MjModel.from_xml_path(str(path))
        self.model = model
        if timestep_s is not None:
            if not (np.isfinite(timestep_s) and timestep_s > 0):
                raise ValueError(f"timestep_s must be a positive number, got {timestep_s!r}")
            model.opt.timestep = float(timestep_s)
        if integrator is not None:
            if integrator not in INTEGRATORS:
                raise ValueError(f"unknown integrator {integrator!r}; choose from {sorted(INTEGRATORS)}")
            model.opt.integrator = INTEGRATORS[integrator]
        self.joint_names = tuple(joint_names)
        self.params = params if params is not None else ArmParams.uniform(self.joint_names)
        for table in (self.params.friction, self.params.pid):
            unknown = sorted(set(table) - set(self.joint_names))
            if unknown:
                raise ValueError(f"ArmParams names unknown joints {unknown}; the joints are {list(self.joint_names)}")
        self.kernels: "weakref.WeakSet" = weakref.WeakSet()
        """Compiled kernels bound to this arm (re-bound when its friction changes)."""
        self.friction = JointFrictionApplier(
            model, self.joint_names, [self.params.friction_for(j) for j in self.joint_names]
        )
        self.data = mujoco.MjData(model)
        self.dofs = self.friction.dofs
        self.qpos_adr = np.array(
            [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in self.joint_names]
        )
        act = []
        for j in self.joint_names:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)
            ids = [a for a in range(model.nu) if model.actuator_trnid[a, 0] == jid
                   and int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)]
            if len(ids) != 1:
                raise ValueError(f"joint {j!r} needs exactly one joint actuator, found {len(ids)}")
            act.append(ids[0])
        self.actuators = np.array(act, dtype=np.intp)
        self.torque_limit_nm = np.array(
            [model.actuator_ctrlrange[a, 1] if model.actuator_ctrllimited[a] else np.inf for a in act]
        )
        self._ee_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")
        from huminitive_env.fast_step import SubstepKernel, kernel_available, kernel_unavailable_reason

        if compiled is None:
            compiled = kernel_available()
        if compiled and not kernel_available():
            raise RuntimeError(f"compiled kernel unavailable: {kernel_unavailable_reason()}")
        self._kernel = SubstepKernel(self) if compiled else None
        self.update_wear()
        self.reset()

    # -- state ---------------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def dt(self) -> float:
        """Physics timestep [s]."""
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def qpos(self) -> np.ndarray:
        """Joint angles [rad], copy."""
        return self.data.qpos[self.qpos_adr].copy()

    def qvel(self) -> np.ndarray:
        """Joint velocities [rad/s], copy."""
        return self.data.qvel[self.dofs].copy()

    def ee_position(self) -> np.ndarray:
        """Tool point ("ee" site) position in the world [m], copy."""
        return self.data.site_xpos[self._ee_site].copy()

    def friction_torques(self) -> np.ndarray:
        """Friction torque on each joint during the last step [N m] (opposes motion)."""
        return self.friction.friction_torques(self.data)

    def reset(self, qpos: Sequence[float] | None = None, qvel: Sequence[float] | None = None,
              keyframe: str | None = "home") -> None:
        """Reset to a keyframe (if the model has it), then override the arm joints' state."""
        m, d = self.model, self.data
        kid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, keyframe) if keyframe else -1
        if kid >= 0:
            mujoco.mj_resetDataKeyframe(m, d, kid)
        else:
            mujoco.mj_resetData(m, d)
        if qpos is not None:
            d.qpos[self.qpos_adr] = self._checked(qpos, "qpos")
        if qvel is not None:
            d.qvel[self.dofs] = self._checked(qvel, "qvel")
        mujoco.mj_forward(m, d)

    def _checked(self, x, name: str) -> np.ndarray:
        a = np.asarray(x, dtype=float).reshape(-1)
        if a.shape != (self.n_joints,):
            raise ValueError(f"{name} must have {self.n_joints} entries ({', '.join(self.joint_names)}), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite, got {a}")
        return a

    # -- stepping ------------------------------------------------------------------------
    def step(self, torque_nm: Sequence[float], n_substeps: int = 1) -> None:
        """Apply joint torques [N m] (clamped to the actuator limits) for ``n_substeps`` steps."""
        tau = self._checked(torque_nm, "torque_nm")
        m, d, fr = self.model, self.data, self.friction
        d.ctrl[self.actuators] = tau
        if self.wear is not None:
            self.update_wear()
        if self._kernel is not None:
            self._kernel.run(n_substeps)
        else:
            for _ in range(n_substeps):
                fr.update(d)
                mujoco.mj_step(m, d)
        self.operating_time_s += n_substeps * self.dt

    def update_wear(self) -> float:
        """Set the friction's wear factor from :attr:`operating_time_s`; returns it (1 without wear)."""
        if self.wear is None:
            return 1.0
        f = self.wear.factor(self.operating_time_s)
        self.friction.set_wear_factor(f)
        return f

    @property
    def wear_factor(self) -> float:
        """Multiplier of the Coulomb friction now in effect [-]."""
        return self.friction.wear_factor

    def reaction_forces(self, compute: bool = True) -> np.ndarray:
        """|force| each arm joint transmits [N] (:func:`~huminitive_env.friction.joint_reaction_force_n`)."""
        from huminitive_env.friction import joint_reaction_force_n

        return joint_reaction_force_n(self.model, self.data, self.friction.joint_ids, compute=compute)

    def set_friction(self, joint: str, params: JointFriction | PinJointFriction) -> None:
        """Replace one joint's friction parameters (takes effect at the next step; wear kept)."""
        if joint not in self.joint_names:
            raise ValueError(f"unknown joint {joint!r}; joints are {self.joint_names}")
        friction = dict(self.params.friction)
        friction.update({j: self.params.friction_for(j) for j in self.joint_names if j not in friction})
        friction[joint] = params
        self.params = ArmParams(friction=friction, pid=self.params.pid)
        self.friction = JointFrictionApplier(self.model, self.joint_names, [friction[j] for j in self.joint_names])
        self.update_wear()
        for kernel in list(self.kernels):  # every compiled kernel stepping this arm re-reads it
            kernel.bind()
