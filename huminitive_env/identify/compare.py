"""Model against measurement in the three modes a robotics engineer uses.

* ``inverse`` -- the inverse-dynamics torque residual along the measured motion
  (:mod:`huminitive_env.identify.residual`): measured = the filtered logged command (the same
  for every model), model = the command the model needs (its torque, with the residual taken
  back through the actuator effects' gain, so that no effect changes the reference).
* ``closed_loop`` -- replay: the same setpoints through the same PID (gains and initial
  integral from the sidecar) on the model; measured vs simulated encoder positions.
* ``open_loop`` -- multiple shooting: the measured command replayed open loop on windows of
  ``window_s`` (default 0.25 s), each started from the measured (filtered) state; compared is
  the motion within each window (position minus its value at the window start).

Per joint: ``fit_percent = 100 (1 - ||y - y_model|| / ||y - mean(y)||)`` (MATLAB's
``compare``), ``rmse``, ``max_error``; all over the valid samples (filter edges excluded).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from huminitive_env.identify.io import Measurement
from huminitive_env.identify.model import Model
from huminitive_env.identify.residual import Bundle, align_measurement, command_of
from huminitive_env.identify.sim import Plant, initial_integral, pid_from_controller

__all__ = ["metrics", "ModeResult", "Comparison", "compare", "closed_loop_replay", "open_loop_windows", "MODES"]

MODES = ("inverse", "closed_loop", "open_loop")


def metrics(y: np.ndarray, yhat: np.ndarray, joints: Sequence[str]) -> dict:
    out = {}
    for j, name in enumerate(joints):
        a, b = y[:, j], yhat[:, j]
        ok = np.isfinite(a) & np.isfinite(b)
        if not ok.any():
            out[name] = {"fit_percent": float("nan"), "rmse": float("nan"), "max_error": float("nan")}
            continue
        a, b = a[ok], b[ok]
        err = a - b
        den = float(np.linalg.norm(a - a.mean()))
        fit = 100.0 * (1.0 - float(np.linalg.norm(err)) / den) if den > 0 else float("nan")
        out[name] = {"fit_percent": fit, "rmse": float(np.sqrt(np.mean(err ** 2))),
                     "max_error": float(np.max(np.abs(err))), "diverged_fraction": float(1 - ok.mean())}
    return out


@dataclass
class ModeResult:
    mode: str
    quantity: str
    unit: str
    t: np.ndarray
    measured: np.ndarray
    model: np.ndarray
    per_joint: dict
    mask: np.ndarray
    note: str = ""

    @property
    def error(self) -> np.ndarray:
        return self.measured - self.model

    def as_dict(self) -> dict:
        return {"mode": self.mode, "quantity": self.quantity, "unit": self.unit, "per_joint": self.per_joint,
                "note": self.note}


@dataclass
class Comparison:
    model: Model
    joints: tuple
    modes: dict = field(default_factory=dict)
    skipped: dict = field(default_factory=dict)
    bundle: Bundle | None = field(default=None, repr=False)

    def as_dict(self) -> dict:
        return {"model": self.model.describe(), "joints": list(self.joints),
                "modes": {k: v.as_dict() for k, v in self.modes.items()}, "skipped": self.skipped}


def closed_loop_replay(model: Model, meas: Measurement, mask: np.ndarray | None = None) -> ModeResult:
    meas = align_measurement(model, meas)
    if meas.q_ref is None or not meas.controller:
        raise ValueError("closed-loop replay needs setpoints (q_ref_<joint>) and the sidecar's controller")
    plant = Plant(model, meas.dt)
    q_sim, diverged = [], False
    for part in (meas.parts or [meas]):  # each run from its own initial state, through its own controller
        pid = pid_from_controller(part.controller, part.joints, part.dt, source=part.source)
        rec = plant.run(part.n, q_ref=part.q_ref, pid=pid, q0=part.q[0],
                        integral0=initial_integral(part.controller, part.joints))
        q_sim.append(rec.q_meas)
        diverged |= bool(rec.diverged)
    q_sim = np.concatenate(q_sim, axis=0)
    m = np.ones(meas.n, bool) if mask is None else mask
    note = "diverged" if diverged else ""
    return ModeResult("closed_loop", "joint position", "rad", meas.t, meas.q, q_sim,
                      metrics(meas.q[m], q_sim[m], meas.joints), m, note)


def open_loop_windows(model: Model, meas: Measurement, b: Bundle, window_s: float = 0.25,
                      mask: np.ndarray | None = None, warmup: int = 60) -> ModeResult:
    """Open-loop torque replay on consecutive windows, each from the measured state (multiple shooting)."""
    meas = align_measurement(model, meas)
    u = command_of(meas)
    plant = Plant(model, meas.dt)
    n, nj = meas.q.shape
    w = max(2, int(round(window_s / meas.dt)))
    sim = np.full((n, nj), np.nan)
    meas_rel = np.full((n, nj), np.nan)
    valid = b.valid if mask is None else mask
    starts = [k for k in range(0, n - w + 1, w) if valid[k] and valid[k + w - 1]]
    shift = transmission_shift(model, b)
    for k0 in starts:
        rec = _window(plant, u, k0, w, warmup, b, shift)  # actuator states warmed up on the preceding commands
        sim[k0:k0 + w] = rec - rec[0]
        meas_rel[k0:k0 + w] = meas.q[k0:k0 + w] - meas.q[k0]
    m = np.isfinite(meas_rel[:, 0])
    return ModeResult("open_loop", f"joint motion within {window_s:g} s windows", "rad", meas.t, meas_rel, sim,
                      metrics(meas_rel[m], sim[m], meas.joints), m, note=f"{len(starts)} windows")


def transmission_shift(model: Model, b: Bundle) -> np.ndarray | None:
    """How far each link trails its motor-side encoder along the log under ``model``'s transmission effects
    (elasticity, backlash: ``q_link = q_encoder - shift``), ``(n, n_joints)``; ``None`` without transmissions."""
    out = None
    for e in model.effects:
        if e.kind == "transmission" and e.has_hook("id_shift"):
            s = e.id_shift(b, e.values)
            if s is not None:
                out = s if out is None else out + s
    return out


def _window(plant: Plant, u: np.ndarray, k0: int, w: int, warmup: int, b: Bundle,
            link_shift: np.ndarray | None = None) -> np.ndarray:
    """Simulated encoder positions over ``u[k0:k0+w]`` from the filtered measured state at k0 (a transmission's
    spring starts loaded, ``link_shift[k0]``)."""
    ls = None if link_shift is None else link_shift[k0]
    h0 = max(0, k0 - warmup, *[a for a, _ in b.runs if a <= k0])  # the warm-up stays inside k0's run
    if plant.actuator_effects and h0 < k0:
        # run the actuator effects' state over the history, then start the physics at k0
        states = plant.init_actuators(u[h0])
        for k in range(h0, k0):
            plant.actuate(states, u[k])
        rec = plant.run(w, torque=u[k0:k0 + w], q0=b.q[k0] + b.shift0[k0], qd0=b.qd[k0], actuator_states=states,
                        link_shift=ls)
    else:
        rec = plant.run(w, torque=u[k0:k0 + w], q0=b.q[k0] + b.shift0[k0], qd0=b.qd[k0], link_shift=ls)
    return rec.q_meas


def compare(meas: Measurement, model: Model | None = None, modes: Sequence[str] = MODES, *,
            window_s: float = 0.25, bundle: Bundle | None = None) -> Comparison:
    """Compare ``model`` with ``meas`` in the requested ``modes`` (see the module docstring)."""
    model = model or Model(joints=meas.joints)
    bad = [m for m in modes if m not in MODES]
    if bad:
        raise ValueError(f"unknown compare mode(s) {bad}; choose from {list(MODES)}")
    b = bundle or Bundle(model, meas, jacobians=any(e.has_hook("id_shift") for e in model.effects))
    out = Comparison(model=model, joints=b.ctx.joints, bundle=b)
    meas_a = b.meas
    if "inverse" in modes:
        active = [(e, e.values) for e in model.effects]
        r = b.residual(active)  # in units of the logged command
        y = b.u_smooth  # the logged command, filtered: the same reference for every model
        v = b.valid
        out.modes["inverse"] = ModeResult("inverse", "joint torque", "N m", b.t, y, y - r,
                                          metrics(y[v], (y - r)[v], b.ctx.joints), v,
                                          note=f"{b.differentiator} differentiator, {b.cutoff_hz:g} Hz")
    if "closed_loop" in modes:
        if meas_a.q_ref is None or not meas_a.controller:
            out.skipped["closed_loop"] = "no setpoints/controller in the measurement (input = torque)"
        else:
            out.modes["closed_loop"] = closed_loop_replay(model, meas_a, b.valid)
    if "open_loop" in modes:
        out.modes["open_loop"] = open_loop_windows(model, meas_a, b, window_s)
    return out
