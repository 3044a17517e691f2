"""Arm + soft gripper + object: the physics core of the pick-place task (no Gym here).

One physics step (:meth:`PickPlaceSim.substep`) applies, in this order and in this one place:
the arm's PID at the physics rate (joint-target mode), the paper's joint friction bound
(eqs. 4-5; per joint constant or load-dependent, see :class:`~huminitive_env.params.PinJointFriction`,
with the optional wear factor of :class:`~huminitive_env.params.FrictionWear` set once per
:meth:`PickPlaceSim.step` call from the accumulated operating time), the gripper's contact laws (eq. 6 power-law friction and the Rf interface term),
then ``mj_step``, then the damage monitor of the active object.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import mujoco
import numpy as np

from huminitive_env.arm import ARM_JOINT_NAMES, ArmSim
from huminitive_env.fast_step import SubstepKernel, kernel_available, kernel_unavailable_reason
from huminitive_env.gripper import SoftGripper
from huminitive_env.identified_physics import IdentifiedPhysics
from huminitive_env.params import OBJECTS, ArmParams, FingerParams, FrictionWear, ObjectParams, RollerParams
from huminitive_env.pid import PID
from huminitive_env.scene_builder import build_pickplace_spec, set_compliant_contacts

__all__ = ["PickPlaceSim", "ObjectState"]


@dataclass
class ObjectState:
    """Damage bookkeeping of the active object over an episode."""

    peak_contact_force_n: float = 0.0
    max_indentation_m: float = 0.0
    broken: bool = False
    bruised: bool = False


class PickPlaceSim:
    """The composed model and its per-step physics.

    Args:
        objects: object names present in the model (``"egg"``, ``"tomato"``).
        arm_params: per-joint friction and PID gains.
        fingers: three :class:`FingerParams` (default: three default fingers).
        object_params: material numbers by object name (default :data:`OBJECTS`).
        compiled: run substeps in the compiled kernel (:mod:`huminitive_env.fast_step`): True
            requires it, False uses the Python path, None (default) uses it when built.
        rolling_fingertips: False (default) or True / :class:`RollerParams`: the in-grasp rotation
            variant of the gripper (:func:`huminitive_env.scene_builder.build_pickplace_spec`).
        friction_wear: drift of the joints' Coulomb friction over operating time (None: none).
        operating_time_s: operating time already accumulated [s]; :meth:`step` adds to it and
            :meth:`reset` keeps it (the joints age across episodes).
        identified: the effects of an identified model file
            (:class:`huminitive_env.identified_physics.IdentifiedPhysics`): structural edits on the
            scene, its joint friction (unless ``arm_params`` is given), and its per-step effects
            (sensor, actuator, passive torque, state-dependent friction). The compiled kernel runs
            them when they are only sensor offset, lag, saturation and delay
            (:attr:`~huminitive_env.identified_physics.IdentifiedPhysics.kernel_runs_per_step`);
            any other per-step effect runs on the Python substep path (``compiled=True`` is then
            refused).
    """

    def __init__(self, objects: Sequence[str] = ("egg",), arm_params: ArmParams | None = None,
                 fingers: Sequence[FingerParams] | None = None,
                 object_params: Mapping[str, ObjectParams] | None = None,
                 compiled: bool | None = None, rolling_fingertips: bool | RollerParams = False,
                 friction_wear: FrictionWear | None = None, operating_time_s: float = 0.0,
                 identified: IdentifiedPhysics | None = None):
        object_params = dict(OBJECTS if object_params is None else object_params)
        for name in objects:
            if name not in object_params:
                raise ValueError(f"unknown object {name!r}; known: {sorted(object_params)}")
        fingers = tuple(fingers) if fingers is not None else (FingerParams(),) * 3
        self.objects = tuple(objects)
        self.spec = build_pickplace_spec(self.objects, fingers, rolling_fingertips=rolling_fingertips)
        self.identified = identified
        if identified is not None:
            identified.edit_spec(self.spec)
            if arm_params is None:
                arm_params = identified.arm_params()
        model = self.spec.compile()
        set_compliant_contacts(model, {n: object_params[n] for n in self.objects})
        self.arm = ArmSim(params=arm_params, model=model, compiled=False,  # this sim runs its own kernel
                          wear=friction_wear, operating_time_s=operating_time_s)
        self.model, self.data = model, self.arm.data
        self.gripper = SoftGripper(model, fingers, {n: object_params[n] for n in self.objects})
        self.pid = PID([self.arm.params.pid_for(j) for j in ARM_JOINT_NAMES], dt=self.arm.dt,
                       torque_limit_nm=self.arm.torque_limit_nm)
        self.q_target = self.arm.qpos()
        self._tau = np.zeros(self.arm.n_joints)
        self.torque_command = np.zeros(self.arm.n_joints)
        """Joint torque command [N m] while ``use_pid`` is False (see :meth:`set_torque_command`)."""
        self.use_pid = True
        self.work_j = 0.0
        """Mechanical work of the arm's joint motors since reset, sum over joints of |tau * qd| dt [J]."""
        self.state = ObjectState()
        self._object_geom = -1
        self._object_params: ObjectParams | None = None
        self._kernel = None
        self.set_active_object(self.objects[0])
        if identified is not None:
            identified.bind(model, self.arm.dt)
            identified.reset(self._tau)
            if identified.per_step and not identified.kernel_runs_per_step:
                if compiled:
                    raise ValueError(f"the identified model's effects {identified.effect_names()} include per-step "
                                     "effects only the Python substep path runs (the kernel runs sensor_offset, "
                                     "lag, saturation and delay): use compiled=None/False")
                compiled = False
        if compiled is None:
            compiled = kernel_available()
        if compiled:
            if not kernel_available():
                raise RuntimeError(f"compiled kernel unavailable: {kernel_unavailable_reason()}")
            self._kernel = SubstepKernel(self.arm, self.pid)
            if identified is not None and identified.per_step:
                self._kernel.bind_identified(identified, self.torque_command)
            self._bind_kernel_gripper()

    def _bind_kernel_gripper(self) -> None:
        self._kernel.bind_gripper(self.gripper, self.active_object, self.object_body, self._object_geom)

    @property
    def compiled(self) -> bool:
        """True when substeps run in the compiled kernel."""
        return self._kernel is not None

    # -- object bookkeeping ----------------------------------------------------------------
    def set_active_object(self, name: str) -> None:
        if getattr(self.gripper, "active_object", name) != name:
            self.gripper.clear_interface_forces(self.data)
        self.gripper.active_object = name
        self._object_geom = self.gripper.object_geoms[name]
        self._object_params = self.gripper.objects[name]
        self.active_object = name
        self.object_body = self.gripper.object_bodies[name]
        jnt = self.model.body_jntadr[self.object_body]
        self.object_qadr = int(self.model.jnt_qposadr[jnt])
        self.object_dofadr = int(self.model.jnt_dofadr[jnt])
        self.object_rest_z = float(self.model.qpos0[self.object_qadr + 2])
        if self._kernel is not None:
            self._bind_kernel_gripper()

    def object_contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """Normal force [N] and penetration depth [m] of each contact on the active object."""
        d = self.data
        if d.ncon == 0:
            return np.zeros(0), np.zeros(0)
        c = d.contact
        geom = c.geom
        mask = (geom[:, 0] == self._object_geom) | (geom[:, 1] == self._object_geom)
        if not mask.any():
            return np.zeros(0), np.zeros(0)
        adr = c.efc_address[mask]
        force = np.zeros(len(adr))
        valid = adr >= 0  # contacts inside the margin but not active have no constraint row
        force[valid] = d.efc_force[adr[valid]]
        return force, np.maximum(-c.dist[mask], 0.0)

    def _monitor(self) -> None:
        force, depth = self.object_contacts()
        if force.size == 0:
            return
        st = self.state
        st.peak_contact_force_n = max(st.peak_contact_force_n, float(force.max()))
        st.max_indentation_m = max(st.max_indentation_m, float(depth.max()))
        self.update_damage_flags()

    def update_damage_flags(self) -> None:
        """Crack/bruise once the peak force / deepest indentation passed the object's threshold."""
        st, op = self.state, self._object_params
        if op.break_force_n is not None and st.peak_contact_force_n > op.break_force_n:
            st.broken = True
        if op.bruise_indentation_m is not None and st.max_indentation_m > op.bruise_indentation_m:
            st.bruised = True

    # -- stepping --------------------------------------------------------------------------
    def substep(self) -> None:
        """One physics step with every per-step law applied."""
        d, arm, idp = self.data, self.arm, self.identified
        if idp is not None and idp.per_step:
            self._identified_substep_inputs()
        elif self.use_pid:
            self.pid(self.q_target, d.qpos[arm.qpos_adr], out=self._tau)
            d.ctrl[arm.actuators] = self._tau
        arm.friction.update(d)
        if idp is not None:
            idp.apply_forces(self.model, d)
        self.gripper.update(d)
        p = 0.0
        for tau, qd in zip(d.ctrl[arm.actuators].tolist(), d.qvel[arm.dofs].tolist()):
            p += abs(tau * qd)  # same order of operations as the C kernel
        self.work_j += arm.dt * p
        mujoco.mj_step(self.model, d)
        self._monitor()

    def _identified_substep_inputs(self) -> None:
        """Command through the identified model's sensor and actuator effects into ``ctrl``."""
        d, arm, idp = self.data, self.arm, self.identified
        if self.use_pid:
            self.pid(self.q_target, idp.sensed(d.qpos[arm.qpos_adr]), out=self._tau)
            u = self._tau
        else:
            u = self.torque_command
        d.ctrl[arm.actuators] = idp.actuate(u)

    def set_torque_command(self, tau_nm) -> None:
        """Joint torque command [N m] for the steps to come, used while ``use_pid`` is False;
        it reaches the joints through the identified model's actuator effects, if any."""
        tau = np.asarray(tau_nm, dtype=float)
        if tau.shape != self.torque_command.shape or not np.all(np.isfinite(tau)):
            raise ValueError(f"torque command must be {self.torque_command.size} finite numbers [N m], got {tau_nm!r}")
        self.torque_command[:] = tau
        self.data.ctrl[self.arm.actuators] = self.torque_command

    @property
    def operating_time_s(self) -> float:
        """Simulated operating time of the joints, accumulated over every :meth:`step` [s]."""
        return self.arm.operating_time_s

    def step(self, n_substeps: int) -> None:
        """``n_substeps`` physics steps (compiled kernel when available, same physics); the wear
        factor is set first from the operating time, which then advances by ``n_substeps * dt``."""
        arm = self.arm
        if arm.wear is not None:
            arm.update_wear()
        if self._kernel is not None:
            st = self.state
            self.work_j, st.peak_contact_force_n, st.max_indentation_m = self._kernel.run(
                n_substeps, self.q_target if self.use_pid else None, self.work_j,
                st.peak_contact_force_n, st.max_indentation_m)
            self.update_damage_flags()
        else:
            for _ in range(n_substeps):
                self.substep()
        arm.operating_time_s += n_substeps * arm.dt

    def reset(self, arm_qpos: np.ndarray | None = None) -> None:
        """Arm at ``arm_qpos`` (default: home keyframe) at rest, PID primed, damage cleared."""
        self.arm.reset(qpos=arm_qpos)  # mj_resetData clears xfrc_applied
        self.gripper.clear_interface_forces()
        self.q_target = self.arm.qpos()
        self.pid.reset(self.q_target, self.q_target)
        self._tau = np.zeros(self.arm.n_joints)
        self.torque_command[:] = 0.0
        self.data.ctrl[:] = 0.0
        if self.identified is not None:
            self.identified.reset(self._tau)
        self.work_j = 0.0
        self.state = ObjectState()

    def place_object(self, name: str, xy: Sequence[float], yaw_rad: float, park: Sequence[str] = ()) -> None:
        """Put object ``name`` at rest on the floor at ``xy`` [m] with heading ``yaw_rad``;
        move the objects in ``park`` out of the workspace."""
        self.set_active_object(name)
        m, d = self.model, self.data
        for k, other in enumerate(park):
            b = self.gripper.object_bodies[other]
            qa = int(m.jnt_qposadr[m.body_jntadr[b]])
            d.qpos[qa:qa + 3] = [-1.0 - 0.3 * k, -1.0, m.qpos0[qa + 2]]
        qa, va = self.object_qadr, self.object_dofadr
        d.qpos[qa:qa + 3] = [xy[0], xy[1], self.object_rest_z]
        d.qpos[qa + 3:qa + 7] = [np.cos(yaw_rad / 2), 0.0, 0.0, np.sin(yaw_rad / 2)]
        d.qvel[va:va + 6] = 0.0
        mujoco.mj_forward(m, d)
