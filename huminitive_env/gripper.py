"""The soft three-finger gripper in a compiled model: its parameters, contact laws and state.

Contact laws, applied by :meth:`SoftGripper.update` before every physics step:

* Finger friction law (paper eq. 6): the tangential friction bound at pad ``i`` is
  ``F_i = mu_i * s * N_i**m_i``, with ``s`` the object's ``pad_friction_scale``. MuJoCo's contact
  friction is linear in the normal force, so each pad-object pair's coefficient is set to
  ``mu_eff = mu * s * max(N, N_floor)**(m - 1)`` from the pad's normal force ``N`` of the last
  step (its touch sensor). In steady contact ``mu_eff * N = mu * s * N**m`` exactly; below
  ``N_floor = 0.5 N`` the law is linearised (``N**(m-1)`` diverges at zero, and a coefficient
  taken from a near-zero force of the last step would overshoot at the impact of a closing pad).
* Viscous interface friction ``Rf``: a force ``-Rf * v_t`` on the object and ``+Rf * v_t`` on the
  pad while they touch, ``v_t`` the object's velocity relative to the pad, tangential to the
  pad face (the object's centre-of-mass velocity stands for its velocity at the contact).

Pad viscoelasticity (``Ks``, ``Rd``) is the stiffness and damping of the pad's two slide joints,
normal (the pad takes the object's shape) and shear along the approach axis (the object's
weight sags the pad), written into the model once by :meth:`SoftGripper.apply_params` (damping
integrated implicitly).
"""

from __future__ import annotations

import warnings
import weakref
from typing import Sequence

import mujoco
import numpy as np

from huminitive_env.friction import libm_pow
from huminitive_env.params import FingerParams, ObjectParams
from huminitive_env.scene_builder import DRIVEN_ROLLERS, GRIPPER_PREFIX, N_FINGERS, PIVOT_FINGER, object_prefix

__all__ = ["SoftGripper", "N_FLOOR_N"]

N_FLOOR_N = 0.5
"""Normal force below which eq. 6 is linearised [N]."""


def _id(model, objtype, name: str) -> int:
    i = mujoco.mj_name2id(model, objtype, name)
    if i < 0:
        raise ValueError(f"{objtype.name} {name!r} not found in the model")
    return i


class SoftGripper:
    """Named accessors and per-step contact laws of the gripper in one compiled model.

    Args:
        model: the composed model (:func:`huminitive_env.scene_builder.build_pickplace_spec`).
        fingers: three :class:`FingerParams` (Ks, Rd, Rf, mu, m per finger; Mf is applied at build).
        objects: the :class:`ObjectParams` of each object in the model, by name.
    """

    def __init__(self, model: mujoco.MjModel, fingers: Sequence[FingerParams], objects: dict[str, ObjectParams]):
        if len(fingers) != N_FINGERS:
            raise ValueError(f"need {N_FINGERS} FingerParams, got {len(fingers)}")
        self.model = model
        self.fingers = tuple(fingers)
        self.objects = dict(objects)
        J, B, S, A, SENS = (mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_SITE,
                            mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_SENSOR)
        p = GRIPPER_PREFIX
        self.finger_joints = np.array([_id(model, J, f"{p}finger_{i}") for i in range(1, 4)])
        self.pad_joints = np.array([_id(model, J, f"{p}pad_{i}") for i in range(1, 4)])
        self.shear_joints = np.array([_id(model, J, f"{p}pad_shear_{i}") for i in range(1, 4)])
        self.shear_qadr = model.jnt_qposadr[self.shear_joints]
        self.shear_dofs = model.jnt_dofadr[self.shear_joints]
        self.finger_qadr = model.jnt_qposadr[self.finger_joints]
        self.finger_dofs = model.jnt_dofadr[self.finger_joints]
        self.pad_qadr = model.jnt_qposadr[self.pad_joints]
        self.pad_dofs = model.jnt_dofadr[self.pad_joints]
        self.pad_bodies = np.array([_id(model, B, f"{p}pad_{i}") for i in range(1, 4)])
        self.pad_sites = np.array([_id(model, S, f"{p}pad_{i}") for i in range(1, 4)])
        self.grasp_site = _id(model, S, f"{p}grasp_center")
        self.actuator = _id(model, A, f"{p}grip")
        self.touch_adr = np.array([model.sensor_adr[_id(model, SENS, f"{p}pad_{i}_touch")] for i in range(1, 4)])
        # Rolling fingertips (scene_builder.add_rolling_fingertips), if the model has them.
        self.has_rollers = mujoco.mj_name2id(model, J, f"{p}roller_1") >= 0
        if self.has_rollers:
            self.roller_joints = np.array([_id(model, J, f"{p}roller_{i}") for i in DRIVEN_ROLLERS])
            self.roll_actuators = np.array([_id(model, A, f"{p}roll_{i}") for i in DRIVEN_ROLLERS])
            self.roller_radius_m = float(model.geom_size[_id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{p}roller_1"), 0])
            """Radius of the rollers [m] (MJCF, ``rolling_fingertip.xml``)."""
        else:
            self.roller_joints = np.zeros(0, dtype=int)
            self.roll_actuators = np.zeros(0, dtype=int)
            self.roller_radius_m = 0.0
        self.roller_qadr = model.jnt_qposadr[self.roller_joints]
        self.roller_dofs = model.jnt_dofadr[self.roller_joints]
        # pairs pad_i <-> object, per object
        self.object_bodies: dict[str, int] = {}
        self.object_geoms: dict[str, int] = {}
        self._pairs: dict[str, np.ndarray] = {}
        for name in self.objects:
            self.object_bodies[name] = _id(model, B, f"{object_prefix(name)}object")
            self.object_geoms[name] = _id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{object_prefix(name)}object")
            self._pairs[name] = np.array([_id(model, mujoco.mjtObj.mjOBJ_PAIR, f"pad_{i}_{name}") for i in range(1, 4)])
        self._jacp = np.zeros((3, model.nv))
        self.kernels: "weakref.WeakSet" = weakref.WeakSet()
        """Compiled kernels bound to this gripper (re-bound by :meth:`apply_params`)."""
        self.rf_applied = np.zeros((4, 3))
        """Rf forces currently in ``xfrc_applied`` [N]: rows object, pad 1, pad 2, pad 3."""
        self.apply_params()
        self.active_object = next(iter(self.objects))

    # -- parameters ----------------------------------------------------------------------
    def set_fingers(self, fingers: Sequence[FingerParams]) -> None:
        """Replace the three fingers' Ks, Rd, Rf, mu and m (Mf is fixed at model build)."""
        if len(fingers) != N_FINGERS:
            raise ValueError(f"need {N_FINGERS} FingerParams, got {len(fingers)}")
        self.fingers = tuple(fingers)
        self.apply_params()

    def apply_params(self) -> None:
        """Write Ks and Rd into the pad joints (normal and shear); cache the eq. 6 and Rf coefficients."""
        m = self.model
        for joints, dofs in ((self.pad_joints, self.pad_dofs), (self.shear_joints, self.shear_dofs)):
            m.jnt_stiffness[joints] = [f.stiffness_n_per_m for f in self.fingers]
            m.dof_damping[dofs] = [f.damping_ns_per_m for f in self.fingers]
        self._mu = np.array([f.friction_coeff for f in self.fingers])
        self._mexp = np.array([f.friction_exponent for f in self.fingers]) - 1.0
        self._rf = np.array([f.interface_damping_ns_per_m for f in self.fingers])
        # The Rf force is explicit: stable while Rf dt (1/m_pad + 3/M_object) < 2 (the object
        # feels the three pads' dampers at once).
        dt = float(m.opt.timestep)
        for name in self.objects:
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{object_prefix(name)}object")
            for k, rf in enumerate(self._rf):
                gain = rf * dt * (m.body_invweight0[self.pad_bodies[k], 0] + 3.0 * m.body_invweight0[b, 0])
                if gain >= 1.5:
                    warnings.warn(f"finger {k + 1}: interface damping Rf = {rf} N s/m is near or past the stability limit "
                                  f"of the explicit interface force at dt = {dt} s (Rf dt / m = {gain:.2f}, "
                                  "unstable at 2): lower Rf or the timestep", stacklevel=3)
        for kernel in list(getattr(self, "kernels", ())):
            kernel.bind()

    # -- per step ------------------------------------------------------------------------
    def update(self, data: mujoco.MjData) -> None:
        """Eq. 6 friction on the active object's pad pairs and the Rf interface forces."""
        name = self.active_object
        n = np.maximum(data.sensordata[self.touch_adr], N_FLOOR_N)
        mu_eff = self._mu * self.objects[name].pad_friction_scale * libm_pow(n, self._mexp)
        pairs = self._pairs[name]
        self.model.pair_friction[pairs, 0] = mu_eff
        self.model.pair_friction[pairs, 1] = mu_eff
        self._apply_interface_damping(data, name)

    def _apply_interface_damping(self, data: mujoco.MjData, name: str) -> None:
        ob = self.object_bodies[name]
        pads = data.sensordata[self.touch_adr]
        new = np.zeros((4, 3))  # rows: object, pad 1..3 [N]
        if (pads > 0.0).any():
            v_obj = self._com_velocity(data, ob)
            for k in range(3):
                if not pads[k] > 0.0:
                    continue
                v_pad = self._com_velocity(data, int(self.pad_bodies[k]))
                normal = data.site_xmat[self.pad_sites[k]].reshape(3, 3)[:, 0]
                v = v_obj - v_pad
                vn = float(normal[0] * v[0] + normal[1] * v[1] + normal[2] * v[2])
                f = -self._rf[k] * (v - normal * vn)
                new[0] += f
                new[1 + k] = -f
        # Add the change only, so forces a user put in xfrc_applied are kept.
        delta = new - self.rf_applied
        data.xfrc_applied[ob, :3] += delta[0]
        data.xfrc_applied[self.pad_bodies, :3] += delta[1:]
        self.rf_applied[:] = new

    def _com_velocity(self, data: mujoco.MjData, body: int) -> np.ndarray:
        """Linear velocity of a body's centre of mass [m/s] from the *current* qvel.

        ``mj_objectVelocity`` would read ``cvel``, computed before the last integration (one
        step old); the lag destabilises the explicit Rf force. The Jacobian is that of the last
        forward pass (its pose is one step old too, an O(dt) error in direction only)."""
        mujoco.mj_jacBodyCom(self.model, data, self._jacp, None, body)
        out = np.empty(3)
        mujoco.mju_mulMatVec(out, self._jacp, data.qvel)  # the C kernel's very product
        return out

    def clear_interface_forces(self, data: mujoco.MjData | None = None) -> None:
        """Forget (and, given ``data``, remove) the Rf forces applied so far (after resets)."""
        if data is not None:
            data.xfrc_applied[self.object_bodies[self.active_object], :3] -= self.rf_applied[0]
            data.xfrc_applied[self.pad_bodies, :3] -= self.rf_applied[1:]
        self.rf_applied[:] = 0.0

    # -- state ---------------------------------------------------------------------------
    def set_grip(self, data: mujoco.MjData, force_n: float) -> None:
        """Per-finger drive force [N], positive closes (clamped to the actuator's ctrlrange)."""
        lo, hi = self.model.actuator_ctrlrange[self.actuator]
        data.ctrl[self.actuator] = float(np.clip(force_n, lo, hi))

    def pad_normal_forces(self, data: mujoco.MjData) -> np.ndarray:
        """Normal force on each pad from its touch sensor [N]."""
        return data.sensordata[self.touch_adr].copy()

    def finger_positions(self, data) -> np.ndarray:
        """Finger closing travel [m] (0 = open)."""
        return data.qpos[self.finger_qadr].copy()

    def pad_deflections(self, data) -> np.ndarray:
        """Pad displacement relative to its finger [m], positive towards the axis."""
        return data.qpos[self.pad_qadr].copy()

    def pad_shear(self, data) -> np.ndarray:
        """Pad shear displacement along the approach axis [m], positive towards the fingertips."""
        return data.qpos[self.shear_qadr].copy()

    # -- rolling fingertips (in-grasp rotation variant) ----------------------------------
    def _require_rollers(self) -> None:
        if not self.has_rollers:
            raise ValueError("this model has no rolling fingertips: build it with rolling_fingertips=True")

    def set_roll_rate(self, data: mujoco.MjData, rate_rad_s: float) -> None:
        """Rate command of both rollers [rad/s], clamped to the servos' ctrlrange (the servos
        integrate it into their angle setpoints). A positive rate turns a grasped object
        positively about the grasp axis :meth:`grasp_axis` (rolling without slip: at
        ``rate * roller_radius_m / (distance of the roller contact from the grasp axis)``)."""
        self._require_rollers()
        if not np.isfinite(rate_rad_s):
            raise ValueError(f"roll rate must be a finite number [rad/s], got {rate_rad_s!r}")
        lo, hi = self.model.actuator_ctrlrange[self.roll_actuators[0]]
        data.ctrl[self.roll_actuators] = float(np.clip(rate_rad_s, lo, hi))

    def roller_angles(self, data: mujoco.MjData) -> np.ndarray:
        """Hinge angles of the rollers of fingers 1 and 2 [rad] (positive: the object turns positively about the grasp axis)."""
        self._require_rollers()
        return data.qpos[self.roller_qadr].copy()

    def roller_rates(self, data: mujoco.MjData) -> np.ndarray:
        """Hinge rates of the rollers of fingers 1 and 2 [rad/s]."""
        self._require_rollers()
        return data.qvel[self.roller_dofs].copy()

    def grasp_axis(self, data: mujoco.MjData) -> np.ndarray:
        """Unit vector of the grasp axis in the world: from the grasp centre towards the pivot
        finger's pad (:data:`~huminitive_env.scene_builder.PIVOT_FINGER`), at the last forward pass."""
        v = data.xpos[self.pad_bodies[PIVOT_FINGER - 1]] - data.site_xpos[self.grasp_site]
        # only its component across the approach axis (the pad stands off the grasp centre along it)
        a = data.site_xmat[self.grasp_site].reshape(3, 3)[:, 0]
        v = v - a * float(a @ v)
        return v / np.linalg.norm(v)
