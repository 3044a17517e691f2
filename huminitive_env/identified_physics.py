"""An identified model (``huminitive-id fit --out``) acting inside the pick-place simulation.

``huminitive-id`` fits a model = MJCF + effects to measurements (:mod:`huminitive_env.identify`).
:class:`IdentifiedPhysics` carries that model's effects into
:class:`huminitive_env.pickplace_sim.PickPlaceSim`, so a policy trains on the arm that matches
the measurements. Each effect enters through the same hook it uses in the identification
simulation (:class:`huminitive_env.identify.sim.Plant`), now at every 2 ms physics step:

===============================  ===========================================================
hook                             where it acts in the pick-place simulation
===============================  ===========================================================
``friction``                     joint friction (Coulomb, Stribeck, viscous) -> the arm's
                                 :class:`~huminitive_env.params.ArmParams` (paper friction route)
``edit_spec``                    structural edits (payload, link mass, armature) on the scene's
                                 MjSpec before it is compiled
``sense``                        the joint positions the arm's PID sees (sensor offset);
                                 observations stay the simulator's true state, like every other
                                 observation of the environment
``actuator_init/actuator_step``  the PID's torque command on its way to the joint (lag, delay,
                                 saturation), every physics step
``passive_torque``               explicit joint torques (user effects) into ``qfrc_applied``
``friction_bound``               state-dependent dry friction (load-dependent, user effects):
                                 added to ``dof_frictionloss`` before every physics step
===============================  ===========================================================

The model's joints may be any subset of the arm's, in any order (a fit follows the columns of
the measurement); joints it does not name keep the environment's joint friction and pass
commands unchanged. On its joints the identified model replaces the joint friction as a whole:
friction effects it lacks are absent (a model with only ``lag`` has frictionless joints, as the
model claims, MJCF values aside), so the environment refuses ``joint_friction_model="load"``
with it (add a ``load_friction`` effect to the model instead). A
``payload`` fitted on data of the bare arm also contains the gripper's mass, which the scene
already models: fit it on a nominal that includes the gripper, or subtract it.
``friction_bound`` terms (load-dependent friction) are not scaled by a ``FrictionWear`` law.

Transmission effects (backlash, elasticity) put a rotor joint between the motor and the link;
the environment's arm has no rotor, so a model file with them is refused with a clear error
(remove the effect from the file, or simulate it with ``huminitive_env.identify.Plant``).

Friction and structural edits keep the compiled substep kernel. The common per-step effects
(``sensor_offset``, ``lag``, ``saturation``, ``delay``) run in the compiled kernel too
(:attr:`IdentifiedPhysics.kernel_runs_per_step`; the same floating-point operations in the same
order as :meth:`~IdentifiedPhysics.sensed` / :meth:`~IdentifiedPhysics.actuate`, bit for bit);
a model with any other per-step effect (``passive_torque``, ``friction_bound``, user effects)
runs on the Python substep path.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

from huminitive_env.params import ArmParams

__all__ = ["IdentifiedPhysics", "STEP_HOOKS", "KERNEL_EFFECTS"]

STEP_HOOKS = ("sense", "actuator_step", "passive_torque", "friction_bound")
"""Hooks that act every physics step."""

KERNEL_EFFECTS = ("sensor_offset", "lag", "saturation", "delay")
"""The library's per-step effects the compiled kernel also runs (exactly these classes, not subclasses)."""


class IdentifiedPhysics:
    """The effects of one identified model file, bound to a pick-place model.

    Args:
        source: a model file path (``huminitive-id fit --out``) or a
            :class:`huminitive_env.identify.Model`.
        arm_joints: the environment arm's joint names; every joint of the model must be one.
    """

    def __init__(self, source, arm_joints: Sequence[str]):
        from huminitive_env.identify import effects as fx  # imported here: identify is heavy, needed only now
        from huminitive_env.identify.model import Model

        self._fx = fx
        """The identify library's hook chains (sensed_by, actuated_by, ...), shared with its Plant."""

        self.source = str(source) if not isinstance(source, Model) else "<Model>"
        self.model = Model.load(source) if not isinstance(source, Model) else source
        ctx = self.model.ctx
        unknown = [j for j in ctx.joints if j not in arm_joints]
        if unknown:
            raise ValueError(f"{self.source}: joints {unknown} are not joints of the environment's arm "
                             f"{list(arm_joints)}")
        transmissions = [e.name for e in self.model.effects if getattr(e, "kind", "") == "transmission"]
        if transmissions:
            raise ValueError(f"{self.source}: effects {transmissions} add a rotor joint between motor and link, "
                             "which the environment's arm does not have; remove them from the model file or "
                             "simulate them with huminitive_env.identify.Plant")
        self.joints = tuple(ctx.joints)
        self._cols = np.array([list(arm_joints).index(j) for j in self.joints], dtype=np.intp)
        """The model's joints as indices into the arm's joint vectors (any order, any subset)."""
        self.effects = tuple(self.model.effects)
        self.sensors = [e for e in self.effects if e.has_hook("sense")]
        self.actuators = [e for e in self.effects if e.has_hook("actuator_step")]
        self.passive = [e for e in self.effects if e.has_hook("passive_torque")]
        self.bounds = [e for e in self.effects if e.has_hook("friction_bound")]
        self.ctx = None
        self._act_states: list = []

    # ------------------------------------------------------------------ build time
    @property
    def per_step(self) -> bool:
        """True when some effect acts every physics step (see :attr:`kernel_runs_per_step`)."""
        return bool(self.sensors or self.actuators or self.passive or self.bounds)

    @property
    def kernel_runs_per_step(self) -> bool:
        """True when the compiled kernel can run every per-step effect of the model: they are only
        the library's ``sensor_offset``, ``lag``, ``saturation`` and ``delay`` (no passive torque,
        friction bound or user hook), each on distinct joints."""
        from huminitive_env.identify.effects import ActuatorLag, InputDelay, SensorOffset, TorqueSaturation

        kinds = {SensorOffset, ActuatorLag, TorqueSaturation, InputDelay}
        for e in self.effects:
            if not any(e.has_hook(h) for h in STEP_HOOKS):
                continue
            if type(e) not in kinds or len(set(e.joints)) != len(e.joints):
                return False
            if any(e.has_hook(h) for h in ("passive_torque", "friction_bound")):
                return False
        return len(self.joints) <= 8 and len(self.sensors) <= 8 and len(self.actuators) <= 8

    def kernel_plan(self) -> tuple[list[dict], list[dict]]:
        """The per-step effects as the compiled kernel runs them (after :meth:`reset`):
        ``(sensors, actuators)``, each a list in model order of dicts with ``kind``, ``cols`` (arm
        columns of the effect's joints), ``midx`` (their index among the model's joints), ``p``
        (offset [rad], lag alpha, or limit [N m]) and ``state`` (the effect's own state dict: the
        kernel points at its arrays, which :meth:`reset` and :meth:`set_actuator_states` update in
        place)."""
        if not self.kernel_runs_per_step:
            raise ValueError(f"{self.source}: effects {self.effect_names()} include per-step effects the compiled "
                             "kernel does not run")
        ctx = self.ctx

        def base(e):
            midx = np.asarray(e.idx(ctx), dtype=np.intp)
            return {"kind": e.name, "cols": self._cols[midx], "midx": midx}

        sensors = []
        for e in self.sensors:
            d = base(e)
            d["p"] = np.array(np.broadcast_to(e.values["offset_rad"], (len(d["midx"]),)), dtype=float)
            sensors.append(d)
        actuators = []
        for e, st in zip(self.actuators, self._act_states):
            d = base(e)
            d["state"] = st
            if e.name == "lag":
                d["p"] = st["a"]  # the state's own alpha array (per joint: time_constant_s is per joint)
            elif e.name == "saturation":
                d["p"] = np.array(np.broadcast_to(e.values["limit_nm"], (len(d["midx"]),)), dtype=float)
            else:  # delay: the same step arithmetic as InputDelay.actuator_step
                s = e.values["delay_s"] / ctx.dt
                m = int(math.floor(s))
                d["m"], d["f"] = m, s - m
            actuators.append(d)
        return sensors, actuators

    def effect_names(self) -> list[str]:
        return [e.name for e in self.effects]

    def arm_params(self) -> ArmParams:
        """The model's joint friction (its friction effects and the MJCF's own values)."""
        return self.model.arm_params()

    def edit_spec(self, spec: mujoco.MjSpec) -> None:
        """Apply the structural effects (payload, link mass, armature) to the scene's spec."""
        ctx = self.model.ctx
        for e in self.effects:
            if e.has_hook("edit_spec"):
                try:
                    e.edit_spec(spec, ctx, e.values)
                except Exception as exc:
                    raise ValueError(f"{self.source}: effect {e.name!r} cannot edit the pick-place scene: {exc}") \
                        from None

    def bind(self, model: mujoco.MjModel, dt: float) -> None:
        """Index the effects' joints in the compiled scene (a context with the scene's ids, step ``dt``)."""
        ctx = self.model.ctx.with_dt(dt)
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.joints]
        ctx.model = model
        ctx.jids = np.array(jid)
        ctx.dofs = model.jnt_dofadr[ctx.jids].copy()
        ctx.qadr = model.jnt_qposadr[ctx.jids].copy()
        ctx.actuators = np.array([next(a for a in range(model.nu) if model.actuator_trnid[a, 0] == i)
                                  for i in jid])
        self.ctx = ctx
        self.dofs = ctx.dofs
        self.qadr = ctx.qadr

    # ------------------------------------------------------------------ every physics step
    def reset(self, u0: np.ndarray) -> None:
        """Actuator effects start as if the arm's command ``u0`` [N m] had been held (at rest)."""
        u = np.asarray(u0, float)[self._cols]
        self.set_actuator_states([e.actuator_init(self.ctx, e.values, u) for e in self.actuators])

    def set_actuator_states(self, states: list) -> None:
        """Set the actuator effects' states (as :attr:`_act_states` holds them; copied). Arrays of the
        same shape are copied in place (the compiled kernel points at them); the rest is replaced."""
        old = self._act_states
        if len(old) != len(states):
            self._act_states = copy.deepcopy(list(states))
            return
        for i, (o, n) in enumerate(zip(old, states)):
            if isinstance(o, dict) and isinstance(n, dict) and set(o) == set(n):
                for key, v in n.items():
                    w = o[key]
                    if isinstance(v, np.ndarray) and isinstance(w, np.ndarray) and v.shape == w.shape \
                            and v.dtype == w.dtype:
                        np.copyto(w, v)
                    else:
                        o[key] = copy.deepcopy(v)
            else:
                old[i] = copy.deepcopy(n)

    def sensed(self, q_true: np.ndarray) -> np.ndarray:
        """Joint positions [rad] the PID sees, in the arm's joint order (``q_true`` likewise)."""
        if not self.sensors:
            return q_true
        q = self._fx.sensed_by(self.sensors, q_true[self._cols], self.ctx)
        out = np.array(q_true, dtype=float)
        out[self._cols] = q
        return out

    def actuate(self, u: np.ndarray) -> np.ndarray:
        """The torque [N m] that reaches the arm's joints for its commanded ``u`` (arm order)."""
        if not self.actuators:
            return u
        a = self._fx.actuated_by(self.actuators, self._act_states, u[self._cols], self.ctx)
        out = np.array(u, dtype=float)
        out[self._cols] = a
        return out

    def apply_forces(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Passive torques into ``qfrc_applied`` and friction bounds into ``dof_frictionloss``.

        Call after the joint friction applier wrote this step's bound (it adds to it).
        """
        if self.passive:
            data.qfrc_applied[self.dofs] = self._fx.passive_torque_of(self.passive, data.qpos[self.qadr],
                                                                      data.qvel[self.dofs], self.ctx)
        self._fx.add_friction_bounds(self.bounds, model, data, self.ctx, self.dofs)

    def describe(self) -> str:
        return f"{Path(self.source).name if self.source != '<Model>' else self.source}: {self.model.describe()}"
