"""Load-dependent joint friction for the identification workflow (the ``load_friction`` effect).

The paper's tribometer (sections 3 and 4.2) measured grease-lubricated steel pin-and-bush
contacts: a sliding friction coefficient ``mu`` of 0.08-0.11. In a pin joint the dry friction
torque is then ``mu r |F_joint|``, growing with the force the joint transmits (gravity of the
links beyond, payload, their accelerations). This is the identification counterpart of
:class:`huminitive_env.params.PinJointFriction`.

**What is fitted.** Torque data see only the product ``mu r`` [m]: a joint with twice the pin
radius and half the coefficient has the same friction at every load, so the effect's one
per-joint parameter is ``mu_r_m``. Divide by a pin radius you know (e.g.
:func:`huminitive_env.friction.pin_radius_from_geometry`) to get ``mu``.

**Hooks.**

* simulation (:mod:`huminitive_env.identify.sim`), ``friction_bound``: before every physics step
  the extra ``dof_frictionloss`` ``mu r |F|`` with ``|F|`` from ``mj_rnePostConstraint`` on the
  state the previous step evaluated (one-step lag, as in :class:`~huminitive_env.friction.
  JointFrictionApplier`): stick-slip with the load-dependent bound.
* residual (:mod:`huminitive_env.identify.residual`), ``dry_friction``: the same law along the
  measured motion, ``|F|`` from inverse dynamics of the bare model at every sample
  (``mj_inverse`` then ``mj_rnePostConstraint`` at the filtered ``q, qd, qdd``; cached per bundle).
  Limitation: mass effects in the same model (payload, link mass) change ``|F|`` in the
  simulation but not in this residual's ``|F|`` (bare model).

**Telling it from Coulomb friction.** Along a motion whose load barely changes the two are the
same law (``|F|`` ~ const): the residual is ``|F(t)| sign(qd)`` against ``sign(qd)``, so the
excitation must vary the load. On the built-in arm, make-data's Fourier excitation (0.5 rad,
harmonics to 2 Hz) varies ``|F|`` by 7 % (RMS) at yaw and shoulder and by 18-22 % at elbow and
wrist through the links' accelerations; that is what separates the two in
``tests/test_identify_load.py``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from huminitive_env.friction import joint_reaction_force_n
from huminitive_env.identify.effects import Effect, Param, register_effect

__all__ = ["LoadFriction", "reaction_forces_along"]


def reaction_forces_along(m: mujoco.MjModel, qadr, dofs, jids, q0_full, q, qd, qdd) -> np.ndarray:
    """|force| each joint transmits [N] along a motion ``(q, qd, qdd)`` (each ``(n, n_joints)``),
    by inverse dynamics: ``mj_inverse`` then ``mj_rnePostConstraint`` per sample. ``q0_full`` fills
    the other coordinates; ``m`` should have constraints disabled (free motion)."""
    d = mujoco.MjData(m)
    d.qpos[:] = q0_full[:m.nq]
    n = len(q)
    out = np.empty((n, len(jids)))
    bodies = m.jnt_bodyid[np.asarray(jids, dtype=np.intp)]
    for k in range(n):
        d.qpos[qadr] = q[k]
        d.qvel[dofs] = qd[k]
        d.qacc[dofs] = qdd[k]
        mujoco.mj_inverse(m, d)
        mujoco.mj_rnePostConstraint(m, d)
        f = d.cfrc_int[bodies, 3:6]
        out[k] = np.sqrt(np.sum(f * f, axis=1))
    return out


def _bundle_reaction(b) -> np.ndarray:
    key = "load_friction_reaction"
    if key not in b._cache:
        ctx = b.ctx
        b._cache[key] = reaction_forces_along(b._m_bare, ctx.qadr, ctx.dofs, ctx.jids, ctx.home_full,
                                              b.q, b.qd, b.qdd)
    return b._cache[key]


@register_effect
class LoadFriction(Effect):
    name = "load_friction"
    kind = "friction"
    linear = True
    description = ("Load-dependent Coulomb friction of a lubricated pin-and-bush joint (paper sections 3, 4.2): "
                   "tau = -mu r |F_joint| sign(qd), F_joint the force the joint transmits (gravity, payload, "
                   "acceleration of the links beyond); in the simulation it also holds the joint at rest below "
                   "mu r |F_joint|. mu and r are not separable from torque data: their product is fitted.")
    signature = ("Like Coulomb friction (sign(qd), a step at every velocity reversal) but its size follows the "
                 "joint's transmitted force: residual ~ |F_joint(t)| sign(qd), larger while the links beyond "
                 "accelerate against gravity or carry a payload; separable from Coulomb only where the load varies "
                 "(large accelerations, payload changes).")
    params = (Param("mu_r_m", "m", 0.0, 0.5, 1e-4,
                    "friction coefficient times pin radius, mu r (paper: mu = 0.08-0.11)",
                    truth=(0.06, 0.12), scale="load"),)

    @classmethod
    def default_joints(cls, ctx) -> list[str]:
        """The model's hinge joints (a pin turning in a bush; mu r |F| is a torque)."""
        return [j for j, u in zip(ctx.joints, ctx.position_units) if u == "rad"]

    def _check_hinges(self, ctx) -> None:
        units = dict(zip(ctx.joints, ctx.position_units))
        slides = [j for j in self.joints if units.get(j) != "rad"]
        if not self.joints:
            raise ValueError("load_friction needs hinge joints (a pin in a bush); the model has none")
        if slides:
            raise ValueError(f"load_friction needs hinge joints (a pin in a bush): {slides} are slide joints "
                             "(use coulomb there)")

    def _model_joint_ids(self, m: mujoco.MjModel, ctx) -> np.ndarray:
        cached = self.__dict__.get("_jid_cache")
        if cached is not None and cached[0] is m:
            return cached[1]
        self._check_hinges(ctx)
        ids = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.joints], dtype=np.intp)
        if np.any(ids < 0):
            raise ValueError(f"load_friction: joints {list(self.joints)} not all in the simulated model")
        self.__dict__["_jid_cache"] = (m, ids)
        return ids

    def friction_bound(self, m, d, ctx, p):
        out = np.zeros(ctx.n_joints)
        out[self.idx(ctx)] = p["mu_r_m"] * joint_reaction_force_n(m, d, self._model_joint_ids(m, ctx))
        return out

    def dry_friction(self, b, p):
        self._check_hinges(b.ctx)
        i = self.idx(b.ctx)
        F = _bundle_reaction(b)[:, i]
        moving, bound = np.zeros_like(b.qd), np.zeros_like(b.qd)
        bound[:, i] = p["mu_r_m"] * F
        moving[:, i] = bound[:, i] * np.sign(b.qd[:, i])
        return moving, bound
