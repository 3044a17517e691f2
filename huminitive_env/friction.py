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

**Load-dependent Coulomb part** (:class:`~huminitive_env.params.PinJointFriction`, the paper's
tribometer, sections 3 and 4.2). A pin joint's bound is ``tau_s exp(-c_tr |omega|) + mu r |F|``
with ``|F|`` the force the joint transmits (:func:`joint_reaction_force_n`). ``|F|`` comes from
``mj_rnePostConstraint`` on the data as the previous ``mj_step`` left it, i.e. the load at the
start of the previous physics step: a **one-step lag** (2 ms on the arm), the same kind of
explicitness as the Stribeck factor's velocity. Loads change on the time scale of the arm's
motion (>= 20 ms), so the lag is a bound error of ``d|F|/dt * dt``; a joint at rest sees its exact
static load. One ``mj_rnePostConstraint`` per step is the whole extra cost (measured in
``bench/bench_arm.py``).

**Wear** (:class:`~huminitive_env.params.FrictionWear`): :meth:`JointFrictionApplier.set_wear_factor`
multiplies every joint's Coulomb part (``tau_c``, or ``mu r``) by the law's factor; the Stribeck
and viscous parts are unchanged. Callers set it from the accumulated operating time
(:meth:`huminitive_env.arm.ArmSim.update_wear`), once per control step.

Limitation: the bound is written into the *model* (``dof_frictionloss``), so several ``MjData``
stepping one ``MjModel`` at once would share it; use one model per data.
"""

from __future__ import annotations

import math
import warnings
from typing import Sequence

import mujoco
import numpy as np

from huminitive_env.params import JointFriction, PinJointFriction


def libm_exp(x: np.ndarray) -> np.ndarray:
    """``exp`` of each element in place, with the C library's ``exp`` (Python's ``math.exp``).

    The compiled substep kernel calls libm's ``exp``; numpy's ``np.exp`` dispatches to SIMD code (AVX-512 on
    some CPUs) whose last bit can differ. For the few joints of a step, the scalar loop keeps the Python path
    bit-identical to the kernel on every CPU."""
    if x.dtype != np.float64:
        raise TypeError(f"libm_exp works in place on float64 arrays, got {x.dtype}")
    flat = x.reshape(-1)
    for i in range(flat.shape[0]):
        flat[i] = math.exp(flat[i])
    return x


def libm_pow(base, exponent) -> np.ndarray:
    """``base ** exponent`` elementwise (numpy broadcasting) with the C library's ``pow`` (see :func:`libm_exp`);
    where C's pow has no real value (a negative base to a fractional power) the result is NaN, as numpy's."""
    b, e = np.broadcast_arrays(np.asarray(base, dtype=float), np.asarray(exponent, dtype=float))
    out = np.empty(b.shape)
    of = out.reshape(-1)
    for i, (x, y) in enumerate(zip(b.reshape(-1), e.reshape(-1))):
        try:
            of[i] = math.pow(float(x), float(y))
        except ValueError:  # a negative base to a fractional power (also 0 to a negative power)
            of[i] = math.inf if x == 0.0 else math.nan
        except OverflowError:
            of[i] = math.inf
    return out


__all__ = ["friction_torque", "dry_friction_bound", "joint_reaction_force_n", "pin_radius_from_geometry",
           "JointFrictionApplier"]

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
    return _force_norm(data.cfrc_int[bodies])


def _force_norm(cfrc: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``sqrt(fx fx + fy fy + fz fz)`` of spatial forces ``(n, 6)``, summed in this order (the C
    kernel's order, so both give the same bits; ``np.linalg.norm`` may sum differently)."""
    f = cfrc
    s = f[:, 3] * f[:, 3] + f[:, 4] * f[:, 4]
    s += f[:, 5] * f[:, 5]
    return np.sqrt(s, out=out)


_LINK_GEOMS = (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE))


def _link_radius_m(model: mujoco.MjModel, body: int) -> float | None:
    radii = [float(model.geom_size[g, 0]) for g in range(model.ngeom)
             if int(model.geom_bodyid[g]) == body and int(model.geom_type[g]) in _LINK_GEOMS]
    return max(radii) if radii else None


def pin_radius_from_geometry(model: mujoco.MjModel, joint_id: int) -> float:
    """Default pin radius of a joint [m]: half the radius of the thinner of the two links it joins.

    A link's radius is that of its (largest) cylinder or capsule geom; on the Huminitive arm these
    are the Table 4 links as Al6061 cylinders, ``r = sqrt(m / (rho pi L))``. The pin and the bush
    wall around it then share the thinner link's section equally. A body without such a geom (the
    world of a bare scene) does not count; if neither has one, pass ``pin_radius_m`` explicitly.
    """
    child = int(model.jnt_bodyid[joint_id])
    parent = int(model.body_parentid[child])
    radii = [r for r in (_link_radius_m(model, child), _link_radius_m(model, parent)) if r is not None]
    if not radii:
        name = model.joint(joint_id).name
        raise ValueError(f"joint {name!r}: no cylinder or capsule link geom on either side to derive a pin "
                         "radius from; give PinJointFriction(pin_radius_m=...)")
    return 0.5 * min(radii)


class JointFrictionApplier:
    """Applies per-joint :class:`JointFriction` or :class:`PinJointFriction` to a compiled MuJoCo
    model at every step.

    Call :meth:`update` before each ``mj_step`` (the :class:`huminitive_env.arm.ArmSim` step
    loop does). :meth:`friction_torques` returns the friction torque that acted on each joint
    during the last step (constraint force plus viscous force), signed as a generalized force
    (it opposes the motion). Per joint, the dry bound written into ``dof_frictionloss`` is::

        tc_eff + dtau exp(-c_tr |qd|) + mur_eff |F_joint|

    with, for a constant joint, ``tc_eff = tau_c * wear``, ``dtau = tau_brk - tau_c``, ``mur = 0``;
    for a pin joint ``tc = 0``, ``dtau = tau_s``, ``mur_eff = mu r * wear`` (load term evaluated
    only when some joint is a pin joint).
    """

    def __init__(self, model: mujoco.MjModel, joint_names: Sequence[str],
                 params: Sequence[JointFriction | PinJointFriction]):
        if len(joint_names) != len(params):
            raise ValueError(f"{len(joint_names)} joints but {len(params)} friction parameter sets")
        self.model = model
        self.joint_names = tuple(joint_names)
        self.params = tuple(params)
        dofs, jids = [], []
        for name in joint_names:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ValueError(f"joint {name!r} not in the model")
            if int(model.jnt_type[jid]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise ValueError(f"joint {name!r} is not a 1-dof joint")
            dofs.append(int(model.jnt_dofadr[jid]))
            jids.append(jid)
        self.dofs = np.array(dofs, dtype=np.intp)
        self.joint_ids = np.array(jids, dtype=np.intp)
        self.bodies = model.jnt_bodyid[self.joint_ids].astype(np.intp)
        n = len(dofs)
        tc, dtau, f, ct = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        mur = np.zeros(n)
        self.pin_radius_m = np.full(n, np.nan)
        """Pin radius of each pin joint [m] (NaN for constant-parameter joints)."""
        for i, (jid, p) in enumerate(zip(jids, params)):
            if isinstance(p, PinJointFriction):
                if int(model.jnt_type[jid]) != int(mujoco.mjtJoint.mjJNT_HINGE):
                    raise ValueError(f"joint {joint_names[i]!r}: PinJointFriction (a pin turning in its bush) needs a "
                                     "hinge joint; use JointFriction on a slide joint")
                r = p.pin_radius_m if p.pin_radius_m is not None else pin_radius_from_geometry(model, jid)
                self.pin_radius_m[i] = r
                mur[i] = p.friction_coeff * r
                dtau[i] = p.stribeck_torque_nm
                f[i] = p.viscous_coeff_nms_per_rad
                ct[i] = p.transition_coeff_s_per_rad
            elif isinstance(p, JointFriction):
                tc[i] = p.coulomb_torque_nm
                dtau[i] = p.breakaway_torque_nm - p.coulomb_torque_nm
                f[i] = p.viscous_coeff_nms_per_rad
                ct[i] = p.transition_coeff_s_per_rad
            else:
                raise ValueError(f"joint {joint_names[i]!r}: friction must be a JointFriction or PinJointFriction, "
                                 f"got {type(p).__name__}")
        self.load_dependent = bool(np.any([isinstance(p, PinJointFriction) for p in params]))
        """True when some joint's Coulomb part follows its load (one mj_rnePostConstraint per step)."""
        self._tc0, self._mur0 = tc, mur
        self._tc = tc.copy()  # effective (wear-scaled) values, updated in place: the kernel points at them
        self._mur = mur.copy()
        self._dtau = dtau
        self._neg_ct = -ct
        self.wear_factor = 1.0
        """Multiplier of the Coulomb parts now in effect (:meth:`set_wear_factor`) [-]."""
        self.reaction_force_n = np.zeros(n)
        """|F_joint| used for the last bound of each joint [N] (zeros unless :attr:`load_dependent`)."""
        self._buf = np.empty(n)
        self._buf2 = np.empty(n)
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

    def set_wear_factor(self, factor: float) -> None:
        """Scale every joint's Coulomb part (``tau_c`` or ``mu r``) by ``factor`` from the next step on."""
        factor = float(factor)
        if not (np.isfinite(factor) and factor >= 0):
            raise ValueError(f"wear factor must be finite and >= 0, got {factor!r}")
        np.multiply(self._tc0, factor, out=self._tc)
        np.multiply(self._mur0, factor, out=self._mur)
        self.wear_factor = factor

    @property
    def coulomb_coeff_m(self) -> np.ndarray:
        """``mu r`` now in effect per joint (wear included; 0 for constant joints) [m], copy."""
        return self._mur.copy()

    def load_coulomb_torque_nm(self) -> np.ndarray:
        """Load-dependent Coulomb bound of the last update, ``mu r |F|`` per joint [N m]."""
        return self._mur * self.reaction_force_n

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
        libm_exp(buf)
        np.multiply(buf, self._dtau, out=buf)
        if bound is None:
            bound = self._buf2
        np.add(buf, self._tc, out=bound)
        if self.load_dependent:
            # |F| of the state the last mj_step evaluated (one-step lag), the C kernel's arithmetic
            mujoco.mj_rnePostConstraint(self.model, data)
            F = _force_norm(data.cfrc_int[self.bodies], out=self.reaction_force_n)
            np.multiply(self._mur, F, out=buf)
            np.add(bound, buf, out=bound)
        if views[2] is None:
            self.model.dof_frictionloss[self.dofs] = bound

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
