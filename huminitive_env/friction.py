"""The paper's combined joint friction (eqs. 4-5, Table 3) and how it enters MuJoCo.

Two pieces, kept apart:

* :func:`friction_torque` -- the pure, vectorised law ``tau_f(omega)`` exactly as Simscape's
  Rotational Friction block (the paper's ref. [56]), for analysis, plots and identification.
* :class:`JointFrictionApplier` -- applies the same law inside the simulation at every physics
  step, per joint, without the stiffness of the explicit linear region.

**How the law enters MuJoCo (the friction route).** The explicit law is stiff: its linear
region has slope ``tau_f(w_th)/w_th ~ 2.5e5 N m s/rad``, so an explicit force is stable only
for ``dt < 2 J / 2.5e5 ~ 8e-7 s`` (measured: 5e-7 s on the yaw joint). Instead we split it:

* viscous part ``f * omega`` -> the joint's ``dof_damping`` (integrated implicitly by the
  ``implicitfast`` integrator);
* dry part ``tau_c + (tau_brk - tau_c) exp(-c_tr |omega|)`` -> the joint's ``dof_frictionloss``,
  a constraint-based dry friction whose force is bounded by that value. It holds the joint at
  rest against any torque below the bound (true stiction, no chatter) and opposes sliding with
  exactly the bound. The bound is refreshed before every ``mj_step`` from the current velocity
  (explicit in the smooth Stribeck factor only, whose velocity scale ``1/c_tr = 0.1 rad/s`` is
  far from stiff).

In steady sliding this reproduces ``tau_f`` exactly; inside the stick band the constraint
replaces the paper's regularising linear region (``|omega| < 1e-4 rad/s``) by a soft
constraint whose creep (measured 1.5e-5 rad/s on the arm's yaw joint and 4.8e-5 rad/s on a
bare hinge at 0.9 x breakaway) is set by ``solreffriction``/``solimpfriction`` in the MJCF;
MuJoCo's default softness creeps at ~50 rad/s, so :class:`JointFrictionApplier` warns about
joints that keep it. The routes (explicit exact law, smooth explicit law, LuGre, this one) are
measured in ``bench/bench_friction_routes.py`` and compared in ``docs/friction_routes.md``.

Limitation: the bound is written into the *model* (``dof_frictionloss``), so several ``MjData``
stepping one ``MjModel`` at once would share it; use one model per data.
"""

from __future__ import annotations

import warnings
from typing import Sequence

import mujoco
import numpy as np

from huminitive_env.params import JointFriction

__all__ = ["friction_torque", "dry_friction_bound", "joint_reaction_force_n", "JointFrictionApplier"]

_FRICTION_DOF = int(mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)


def _as_arrays(params: JointFriction | Sequence[JointFriction]):
    if isinstance(params, JointFriction):
        params = [params]
    tb = np.array([p.breakaway_torque_nm for p in params], dtype=float)
    tc = np.array([p.coulomb_torque_nm for p in params], dtype=float)
    f = np.array([p.viscous_coeff_nms_per_rad for p in params], dtype=float)
    ct = np.array([p.transition_coeff_s_per_rad for p in params], dtype=float)
    wth = np.array([p.linear_threshold_rad_s for p in params], dtype=float)
    if len(params) == 1:
        return tb[0], tc[0], f[0], ct[0], wth[0]
    return tb, tc, f, ct, wth


def friction_torque(omega, params: JointFriction | Sequence[JointFriction]) -> np.ndarray:
    """Friction torque ``tau_f(omega)`` [N m] of eqs. 4-5 (Simscape Rotational Friction).

    ``omega`` [rad/s] is any array; ``params`` is one :class:`JointFriction` (broadcast) or one
    per element of the last axis of ``omega``. The torque opposes motion in the sense that it
    is the resisting torque: a joint sliding at ``omega`` feels ``-tau_f(omega)``.

        |w| >= w_th:  tau_f = (tau_c + (tau_brk - tau_c) exp(-c_tr |w|)) sign(w) + f w
        |w| <  w_th:  tau_f = w * tau_f(w_th) / w_th
    """
    w = np.asarray(omega, dtype=float)
    tb, tc, f, ct, wth = _as_arrays(params)
    aw = np.abs(w)
    sliding = (tc + (tb - tc) * np.exp(-ct * aw)) * np.sign(w) + f * w
    at_threshold = tc + (tb - tc) * np.exp(-ct * wth) + f * wth
    linear = w * at_threshold / wth
    return np.where(aw >= wth, sliding, linear)


def dry_friction_bound(omega, params: JointFriction | Sequence[JointFriction]) -> np.ndarray:
    """Dry (non-viscous) part of ``|tau_f|``: ``tau_c + (tau_brk - tau_c) exp(-c_tr |omega|)`` [N m]."""
    tb, tc, _, ct, _ = _as_arrays(params)
    return tc + (tb - tc) * np.exp(-ct * np.abs(np.asarray(omega, dtype=float)))


def joint_reaction_force_n(model: mujoco.MjModel, data: mujoco.MjData, joint_ids, *,
                           compute: bool = True) -> np.ndarray:
    """Magnitude of the force each joint transmits [N], shape ``(len(joint_ids),)``.

    The force the parent body exerts on the joint's child body (and, through it, on the whole
    subtree beyond): the translational part of MuJoCo's ``cfrc_int`` of the joint's body. It
    includes gravity, payload, inertial (acceleration) and contact loads carried by the joint.
    The full 3-D magnitude is used: a pin in a bush carries the radial load, and the axial load
    on its shoulder sees the same lubricated contact (the paper's tribometer pin-and-bush).

    ``cfrc_int`` is filled by ``mj_rnePostConstraint``; with ``compute=True`` (default) it is
    called here, on the state of the last ``mj_forward``/``mj_step`` evaluation held in
    ``data`` (before ``mj_step`` this is the previous step's load: a one-step lag).
    """
    if compute:
        mujoco.mj_rnePostConstraint(model, data)
    bodies = model.jnt_bodyid[np.asarray(joint_ids, dtype=np.intp)]
    return np.linalg.norm(data.cfrc_int[bodies, 3:6], axis=1)


class JointFrictionApplier:
    """Applies per-joint :class:`JointFriction` to a compiled MuJoCo model at every step.

    Call :meth:`update` before each ``mj_step`` (the :class:`huminitive_env.arm.ArmSim` step
    loop does). :meth:`friction_torques` returns the friction torque that acted on each joint
    during the last step (constraint force plus viscous force), signed as a generalized force
    (it opposes the motion).
    """

    def __init__(self, model: mujoco.MjModel, joint_names: Sequence[str], params: Sequence[JointFriction]):
        if len(joint_names) != len(params):
            raise ValueError(f"{len(joint_names)} joints but {len(params)} friction parameter sets")
        self.model = model
        self.joint_names = tuple(joint_names)
        self.params = tuple(params)
        dofs = []
        for name in joint_names:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ValueError(f"joint {name!r} not in the model")
            if int(model.jnt_type[jid]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise ValueError(f"joint {name!r} is not a 1-dof joint")
            dofs.append(int(model.jnt_dofadr[jid]))
        self.dofs = np.array(dofs, dtype=np.intp)
        tb, tc, f, ct, _ = (np.atleast_1d(a).astype(float) for a in _as_arrays(list(params)))
        self._tc = tc
        self._dtau = tb - tc
        self._neg_ct = -ct
        self._buf = np.empty(len(dofs))
        order = np.argsort(self.dofs)
        self.dofs_sorted = self.dofs[order]
        self._sorted_to_joint = order
        # Viscous part: constant, integrated implicitly by MuJoCo.
        model.dof_damping[self.dofs] = f
        soft = [n for n, dof in zip(joint_names, dofs) if model.dof_solimp[dof, 1] < 0.999]
        if soft:
            warnings.warn(
                f"joints {soft} keep MuJoCo's default dry-friction softness (solreffriction/solimpfriction): "
                "they creep under torques below breakaway; set solreffriction='0.004 1' "
                "solimpfriction='0.9999 0.9999 0.001 0.5 2' on them (see assets/huminitive_arm/robot.xml)",
                stacklevel=3,
            )
        self._views: tuple | None = None  # (data, qvel view, frictionloss view), bound lazily

    def _bind(self, data: mujoco.MjData):
        """Cache numpy views of the joints' velocities and friction bounds (hot path)."""
        d0, d1 = int(self.dofs[0]), int(self.dofs[-1]) + 1
        if np.array_equal(self.dofs, np.arange(d0, d1)):
            qvel, bound = data.qvel[d0:d1], self.model.dof_frictionloss[d0:d1]
        else:  # non-contiguous dofs: gather/scatter (slower, still correct)
            qvel, bound = None, None
        self._views = (data, qvel, bound)
        return self._views

    def update(self, data: mujoco.MjData) -> None:
        """Set each joint's dry-friction bound from its current velocity (before ``mj_step``)."""
        views = self._views
        if views is None or views[0] is not data:
            views = self._bind(data)
        _, qvel, bound = views
        buf = self._buf
        np.abs(qvel if qvel is not None else data.qvel[self.dofs], out=buf)
        np.multiply(buf, self._neg_ct, out=buf)
        np.exp(buf, out=buf)
        np.multiply(buf, self._dtau, out=buf)
        if bound is not None:
            np.add(buf, self._tc, out=bound)
        else:
            self.model.dof_frictionloss[self.dofs] = buf + self._tc

    def friction_torques(self, data: mujoco.MjData) -> np.ndarray:
        """Friction torque on each joint in the last step [N m], generalized-force sign."""
        out = -self.model.dof_damping[self.dofs] * data.qvel[self.dofs]
        nefc = data.nefc
        if nefc:
            rows = np.flatnonzero(data.efc_type[:nefc] == _FRICTION_DOF)
            if rows.size:
                # efc_id of a dof-friction row is its dof; the row's Jacobian is +1 on that dof.
                k = np.searchsorted(self.dofs_sorted, data.efc_id[rows])
                k = np.clip(k, 0, len(self.dofs) - 1)
                hit = self.dofs_sorted[k] == data.efc_id[rows]
                np.add.at(out, self._sorted_to_joint[k[hit]], data.efc_force[rows][hit])
        return out
