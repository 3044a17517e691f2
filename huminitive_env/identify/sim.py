"""Simulating a :class:`~huminitive_env.identify.model.Model`: the plant the effects act on.

:class:`Plant` compiles the model's MJCF with the effects' structural edits, applies the
joint friction exactly as :class:`huminitive_env.arm.ArmSim` does
(:class:`~huminitive_env.friction.JointFrictionApplier`: dry part through
``dof_frictionloss``, viscous through ``dof_damping``), and around each sample runs, in order:

1. measurement: the position the encoder reports (rotor side for transmissions) through
   the sensor effects (and, for :func:`make_data`, noise and quantisation);
2. input: the PID (same discretisation as :class:`huminitive_env.pid.PID`) on that
   measurement, or a given torque;
3. actuator effects on the command (lag, delay, saturation), then the actuator limit, every physics step
   while the sample's command is held (:attr:`Plant.act_ctx`);
4. explicit ``passive_torque`` of user effects into ``qfrc_applied``;
5. ``substeps`` physics steps (friction bound refreshed before each: the paper's law plus
   the ``friction_bound`` hook of state-dependent effects).

Row ``k`` of a record holds ``t_k``, the measurement at ``t_k`` and the command applied
over ``[t_k, t_k+1)``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import mujoco
import numpy as np

from huminitive_env.friction import JointFrictionApplier
from huminitive_env.identify.effects import (ROTOR_MAX_SUBSTEPS, actuated_by, add_friction_bounds, passive_torque_of,
                                             resolving_step_s, sensed_by)
from huminitive_env.identify.model import Model
from huminitive_env.params import PIDGains
from huminitive_env.pid import PID

__all__ = ["Plant", "SimRecord", "pid_from_controller", "controller_dict", "reconstruct_command",
           "initial_integral"]


def controller_dict(gains: Sequence[PIDGains], joints: Sequence[str], torque_limit: Sequence[float],
                    rate_hz: float) -> dict:
    """The sidecar's description of a joint PID (see docs/identify.md)."""
    return {
        "type": "pid",
        "rate_hz": float(rate_hz),
        "gains": {j: {"p": g.p, "i": g.i, "d": g.d, "n": g.n, "integrator_limit_nm": g.integrator_limit_nm}
                  for j, g in zip(joints, gains)},
        "torque_limit_nm": {j: (float(x) if math.isfinite(x) else None) for j, x in zip(joints, torque_limit)},
        "integrator": "forward_euler",
        "derivative_filter": "backward_euler",
        "derivative_on": "error",
        "anti_windup": True,
        "primed": True,
        "initial_integral_nm": {j: 0.0 for j in joints},
    }


def initial_integral(controller: dict | None, joints: Sequence[str]) -> np.ndarray | None:
    """The integral term the PID held when the log started (``controller.initial_integral_nm``)."""
    if not controller:
        return None
    ii = controller.get("initial_integral_nm")
    if not ii:
        return None
    return np.array([float(ii.get(j, 0.0)) for j in joints])


def pid_from_controller(controller: dict, joints: Sequence[str], dt: float, source: str = "sidecar") -> PID:
    """Build the :class:`~huminitive_env.pid.PID` a sidecar's ``controller`` entry describes."""
    if not isinstance(controller, dict) or controller.get("type") != "pid":
        raise ValueError(f"{source}: controller must be an object with \"type\": \"pid\"")
    gains = controller.get("gains") or {}
    missing = [j for j in joints if j not in gains]
    if missing:
        raise ValueError(f"{source}: controller.gains has no entry for joint {missing[0]!r}")
    try:
        g = [PIDGains(**{k: float(v) for k, v in gains[j].items()}) for j in joints]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: controller.gains: {exc}") from None
    lim = controller.get("torque_limit_nm") or {}
    limit = [float(lim[j]) if lim.get(j) is not None else math.inf for j in joints]
    rate = controller.get("rate_hz")
    if rate is not None and abs(float(rate) * dt - 1.0) > 0.01:
        raise ValueError(f"{source}: controller.rate_hz = {rate} but the data are sampled at {1 / dt:g} Hz; "
                         "the PID must run once per sample")
    return PID(g, dt=dt, torque_limit_nm=limit, integrator=controller.get("integrator", "forward_euler"),
               derivative_filter=controller.get("derivative_filter", "backward_euler"),
               derivative_on=controller.get("derivative_on", "error"),
               anti_windup=bool(controller.get("anti_windup", True)))


def reconstruct_command(meas) -> np.ndarray:
    """The PID's command at every sample, recomputed from the setpoints and the measured positions.

    The PID is deterministic given its inputs, so for data recorded in closed loop (``input =
    "setpoint"``) this is exactly the command the drive received.
    """
    pid = pid_from_controller(meas.controller, meas.joints, meas.dt, source=meas.source)
    if meas.controller.get("primed", True):
        pid.reset(meas.q_ref[0], meas.q[0], integral_nm=initial_integral(meas.controller, meas.joints))
    out = np.empty_like(meas.q)
    for k in range(meas.n):
        pid(meas.q_ref[k], meas.q[k], out=out[k])
    return out


@dataclass
class SimRecord:
    t: np.ndarray
    q_meas: np.ndarray
    """What the encoders report (after sensor effects), ``(n, n_joints)`` [rad]."""
    q_link: np.ndarray
    """True link angle [rad]."""
    qd_link: np.ndarray
    u: np.ndarray
    """Command at each sample [N m] (PID output or given torque)."""
    applied: np.ndarray
    """Torque the actuators delivered after actuator effects and limits [N m]."""
    diverged: bool = False


class Plant:
    """A model compiled for simulation, stepping at the data's sample period ``dt``."""

    def __init__(self, model: Model, dt: float, substeps: int | None = None):
        self.model = model
        spec, ctx = model.build_spec(model.ctx.with_dt(dt))
        self.ctx = ctx
        try:
            m = spec.compile()
        except Exception as exc:
            raise ValueError(f"could not compile the model with effects {model.describe()}: {exc}") from None
        phys = float(model.ctx.model.opt.timestep)
        if substeps is None:
            substeps = max(1, int(round(dt / phys)))
            # a transmission resonance needs a finer step (none: resolving_step_s is inf and need 0)
            need = math.ceil(dt / resolving_step_s(ctx) - 1e-9)
            substeps = max(substeps, min(need, ROTOR_MAX_SUBSTEPS))
        m.opt.timestep = dt / substeps
        self.substeps = substeps
        self.m = m
        self.d = mujoco.MjData(m)
        self.dt = float(dt)
        joints = ctx.joints
        jid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
        self.link_q = np.array([m.jnt_qposadr[jid(j)] for j in joints])
        self.link_v = np.array([m.jnt_dofadr[jid(j)] for j in joints])
        meas_j = [ctx.rotor_of.get(j, j) for j in joints]
        self.meas_q = np.array([m.jnt_qposadr[jid(j)] for j in meas_j])
        self.meas_v = np.array([m.jnt_dofadr[jid(j)] for j in meas_j])
        self.rotor_joints = [j for j in joints if j in ctx.rotor_of]
        acts = []
        for j, mj in zip(joints, meas_j):
            ids = [a for a in range(m.nu) if m.actuator_trnid[a, 0] == jid(mj)]
            if len(ids) != 1:
                raise ValueError(f"joint {j!r}: expected one actuator, found {len(ids)}")
            acts.append(ids[0])
        self.act = np.array(acts)
        self.gear = m.actuator_gear[self.act, 0].copy()
        # Joint friction: the paper's route, on the link joints (MJCF's own values included).
        fr = model.arm_params()
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="joints .* keep MuJoCo's default dry-friction softness")
            self.friction = JointFrictionApplier(m, joints, [fr.friction_for(j) for j in joints])
        eff = model.effects
        self.bound_effects = [e for e in eff if e.has_hook("friction_bound")]
        self._has_dry = bool(self.bound_effects) or any(f.breakaway_torque_nm > 0 for f in self.friction.params)
        self.actuator_effects = [e for e in eff if e.has_hook("actuator_step")]
        self.act_ctx = ctx.with_dt(dt / substeps) if self.actuator_effects and substeps > 1 else ctx
        """The context actuator effects step with: every physics step (a lag or delay of a fraction of a sample keeps
        its shape within the held sample), so their ``ctx.dt`` is the physics step."""
        self.sensor_effects = [e for e in eff if e.has_hook("sense")]
        self.passive_effects = [e for e in eff if e.has_hook("passive_torque")]
        self.home_full = ctx.home_full
        self._lo = m.actuator_ctrlrange[self.act, 0].copy()
        self._hi = m.actuator_ctrlrange[self.act, 1].copy()
        self._limited = m.actuator_ctrllimited[self.act].astype(bool)

    def reset(self, q_meas0: np.ndarray, qd0: np.ndarray | None = None, link_shift: np.ndarray | None = None) -> None:
        """Start from the measured positions ``q_meas0`` (sensor effects undone). ``link_shift``: how far the link
        trails the motor-side encoder [rad] (a transmission's deflection under load, ``q_link = q_rotor - shift``);
        without it rotor and link start aligned, i.e. with an unloaded spring."""
        m, d = self.m, self.d
        mujoco.mj_resetData(m, d)
        n_home = min(len(self.home_full), m.nq)
        d.qpos[:n_home] = self.home_full[:n_home]
        q_meas0 = np.asarray(q_meas0, float)
        q_true = q_meas0 - (self._sense(q_meas0) - q_meas0)
        d.qpos[self.link_q] = q_true if link_shift is None else q_true - np.asarray(link_shift, float)
        d.qpos[self.meas_q] = q_true
        if qd0 is not None:
            d.qvel[self.link_v] = qd0
            d.qvel[self.meas_v] = qd0
        mujoco.mj_forward(m, d)

    def _sense(self, q_true):
        return sensed_by(self.sensor_effects, q_true, self.ctx)

    def holding_torque(self, q_meas0: np.ndarray) -> np.ndarray:
        """Joint torque that holds the model at rest at ``q_meas0`` (gravity, springs) [N m]."""
        self.reset(q_meas0)
        return (self.d.qfrc_bias[self.link_v] - self.d.qfrc_passive[self.link_v]).copy()

    def init_actuators(self, u0: np.ndarray) -> list:
        """The actuator effects' states, primed at the held command ``u0`` [N m]."""
        return [e.actuator_init(self.act_ctx, e.values, u0) for e in self.actuator_effects]

    def actuate(self, states: list, u: np.ndarray) -> np.ndarray:
        """The applied torque in each physics step of one sample with the command ``u`` held, after the actuator
        effects (advancing ``states``) and the actuator limits, ``(substeps or 1, nj)`` [N m]."""
        n = self.substeps if self.act_ctx is not self.ctx else 1
        a = np.array([actuated_by(self.actuator_effects, states, u.copy(), self.act_ctx) for _ in range(n)])
        return np.where(self._limited, np.clip(a, self._lo, self._hi), a)

    def measure(self) -> np.ndarray:
        return self._sense(self.d.qpos[self.meas_q].copy())

    def run(self, n: int, *, q_ref: np.ndarray | None = None, torque: np.ndarray | None = None,
            pid: PID | None = None, q0: np.ndarray | None = None, qd0: np.ndarray | None = None,
            sensor: Callable[[np.ndarray], np.ndarray] | None = None, t0: float = 0.0,
            prime: bool = True, integral0: np.ndarray | None = None,
            actuator_states: list | None = None, link_shift: np.ndarray | None = None) -> SimRecord:
        """Simulate ``n`` samples, closed loop (``q_ref`` + ``pid``) or open loop (``torque``).

        ``sensor`` post-processes each measurement (noise, quantisation) before the PID sees it.
        """
        if (q_ref is None) == (torque is None):
            raise ValueError("give either q_ref (with pid) or torque")
        nj = self.ctx.n_joints
        if q0 is None:
            q0 = q_ref[0] if q_ref is not None else self.ctx.home
        self.reset(q0, qd0, link_shift)
        m, d, fr = self.m, self.d, self.friction
        rec_qm = np.empty((n, nj))
        rec_ql = np.empty((n, nj))
        rec_qd = np.empty((n, nj))
        rec_u = np.empty((n, nj))
        rec_a = np.empty((n, nj))
        y = self.measure()
        if sensor is not None:
            y = sensor(y)
        if pid is not None and prime:
            pid.reset(q_ref[0], y, integral_nm=integral0)
        u0 = pid(q_ref[0], y) if pid is not None else np.asarray(torque[0], float)
        if pid is not None:  # undo the priming call's state change: re-prime
            pid.reset(q_ref[0], y, integral_nm=integral0) if prime else pid.reset()
        states = actuator_states if actuator_states is not None else self.init_actuators(u0)
        passive = self.passive_effects
        ctrl_idx = self.act
        per_step = self.act_ctx is not self.ctx
        diverged = False
        u = np.empty(nj)
        for k in range(n):
            if k:
                y = self.measure()
                if sensor is not None:
                    y = sensor(y)
            if pid is not None:
                pid(q_ref[k], y, out=u)
            else:
                u[:] = torque[k]
            a_steps = self.actuate(states, u)
            a = a_steps.mean(axis=0) if per_step else a_steps[0]
            rec_qm[k] = y
            rec_ql[k] = d.qpos[self.link_q]
            rec_qd[k] = d.qvel[self.link_v]
            rec_u[k] = u
            rec_a[k] = a
            d.ctrl[ctrl_idx] = a / self.gear
            if passive:
                d.qfrc_applied[self.link_v] = 0.0
                d.qfrc_applied[self.link_v] = passive_torque_of(passive, d.qpos[self.link_q],
                                                                d.qvel[self.link_v], self.ctx)
            if self._has_dry or per_step:
                for s in range(self.substeps):
                    if per_step:
                        d.ctrl[ctrl_idx] = a_steps[s] / self.gear
                    if self._has_dry:
                        fr.update(d)
                        add_friction_bounds(self.bound_effects, m, d, self.ctx, self.link_v)
                    mujoco.mj_step(m, d)
            else:
                mujoco.mj_step(m, d, self.substeps)
            if not np.isfinite(d.qacc[0]) or abs(d.qvel[self.link_v]).max() > 1e3:
                diverged = True
                rec_qm[k + 1:] = np.nan
                rec_ql[k + 1:] = np.nan
                rec_qd[k + 1:] = np.nan
                rec_u[k + 1:] = np.nan
                rec_a[k + 1:] = np.nan
                break
        t = t0 + self.dt * np.arange(n)
        return SimRecord(t=t, q_meas=rec_qm, q_link=rec_ql, qd_link=rec_qd, u=rec_u, applied=rec_a,
                         diverged=diverged)
