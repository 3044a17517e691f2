"""Inverse-dynamics torque residual, and the bundle of precomputed quantities behind it.

Along the measured motion, the motors must have applied ``tau_model = ID(q, qd, qdd) +
sum(effects)``; the residual is ``r = S(A(u)) - tau_model`` with

* ``u`` the command (the file's ``tau_<joint>``, or the PID's output recomputed from the
  setpoints and the measured positions when only setpoints were logged);
* ``A`` the model's actuator effects (lag, delay, saturation) applied to the command history;
* ``S`` a zero-phase low-pass (4th-order Butterworth run forward and backward,
  ``scipy.signal.sosfiltfilt``; cutoff ``cutoff_hz``, default 8 Hz);
* the differentiator: ``q = S(q_m)``, ``qd = S(D1 q_m)``, ``qdd = S(D2 q_m)`` with ``D1``,
  ``D2`` the central first and second differences of the measured positions ``q_m`` (shifted
  by the model's sensor and transmission effects, ``q_true = q_measured - dq``). ``D2`` is
  exactly the acceleration of MuJoCo's semi-implicit Euler step, and torque and motion pass
  through the same linear filter (*consistent filtering*), so the differentiator leaves no
  inertia- or lag-like residual of its own. (The classic Savitzky-Golay differentiator,
  ``differentiator="savgol"``, cubic over ``sg_window_s``, is available; on generated data
  its derivative filters do not match its smoother, which leaves an armature-like residual
  of 60-80 % of the noise floor, see docs/identify.md.)
* ``ID`` MuJoCo's ``mj_inverse`` on the bare MJCF with constraints disabled (free motion:
  no contacts or joint limits). Its joint damping, springs and armature are part of ``ID``;
  its ``frictionloss`` counts as Coulomb friction.
* dry friction (Coulomb, Stribeck, the MJCF's frictionloss): while sliding the law
  ``F(qd) sign(qd)``; at rest (smoothed ``|qd| < 0.02 rad/s``, or the raw encoder moving at most
  1.5 counts within +-3 samples) stiction holds any torque within ``+-F(0)``. The friction
  sequence (law while sliding, clipped imbalance at rest) then passes through ``S`` like the
  torque, and only the imbalance beyond the bound remains as residual.

For effects that shift the state, the bundle keeps ``dID/dq``, ``dID/dqd`` and the mass
matrix (``mjd_inverseFD``) at every sample, so a candidate shift ``dq`` costs three
matrix-vector products instead of a new inverse-dynamics pass; mass-like effects get their
exact linear regressor from one extra inverse pass of an edited model (``id_delta``).
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import mujoco
import numpy as np
from scipy.signal import butter, savgol_filter, sosfiltfilt

from huminitive_env.identify.effects import STICK_VELOCITY_RAD_S, Effect
from huminitive_env.identify.io import Measurement, MeasurementError
from huminitive_env.identify.model import Model

__all__ = ["Bundle", "SG_WINDOW_S", "SG_ORDER", "align_measurement", "command_of"]

SG_WINDOW_S = 0.06
SG_ORDER = 3
CUTOFF_HZ = 8.0
TRIM_S = 0.3
"""Samples within 0.3 s of either end are left out of every fit and score (filter transients)."""
BLOCK_S = 1.0
"""Train/test split: the valid samples are cut into 1 s blocks; every third block is held out."""


def command_of(meas: Measurement) -> np.ndarray:
    """The torque command: logged ``tau`` if present, else the PID recomputed from ``q_ref``."""
    if meas.tau is not None:
        return meas.tau
    from huminitive_env.identify.sim import reconstruct_command

    if meas.parts:  # each run through its own controller, from its own initial state
        return np.concatenate([reconstruct_command(p) for p in meas.parts], axis=0)
    return reconstruct_command(meas)


def require_split(b: "Bundle", train: np.ndarray, test: np.ndarray) -> None:
    """Refuse (MeasurementError, one line) a measurement too short to fit on and to hold a block out of."""
    if not train.any() or not test.any():
        need = 3 * BLOCK_S + 2 * TRIM_S
        raise MeasurementError(f"{b.meas.source}: too short to fit and to hold out a {BLOCK_S:g} s block "
                               f"({b.meas.duration_s:.3g} s of data): log at least {need:.3g} s (or several runs)")


COMMAND_TIMINGS = ("hold", "step")
"""Sidecar ``command_timing``: ``"hold"`` (default: the drive holds each logged command for one sample period while
the robot moves on, as real drives and continuous-time simulators do) or ``"step"`` (the physics advanced exactly
one step of the sample period per logged command, as ``make-data`` does when its plant runs at the log rate)."""


def command_timing(meas: Measurement) -> str:
    t = meas.meta.get("command_timing", "hold")
    if t not in COMMAND_TIMINGS:
        raise MeasurementError(f"{meas.source}: sidecar command_timing must be one of {list(COMMAND_TIMINGS)}, got {t!r}")
    return t


HOLD_STEP_S = 1.25e-3
"""The longest sub-step [s] on which :meth:`Bundle.actuated` runs a lag or delay of a held command: a sample period
is split into ``ceil(dt / HOLD_STEP_S)`` sub-steps (8 at 100 Hz, 2 at 500 Hz, 1 at 1 kHz). A lag's response up to
8 Hz is then within 0.05 % of the closed form at 100 Hz (tests/test_identify_actuator_timing.py). A chain of
memoryless effects (a torque limit) needs none: clipping commutes with the hold."""


def hold_substeps(dt: float, chain) -> int:
    """Sub-steps per sample period ``dt`` [s] for the actuator ``chain`` (``(effect, params)`` pairs)."""
    if all(getattr(type(e), "memoryless", False) for e, _ in chain):
        return 1
    return max(1, math.ceil(dt / HOLD_STEP_S - 1e-9))


def _held_chain(u: np.ndarray, chain, dt: float, ctx) -> np.ndarray:
    """One run's held command ``(m, nj)`` through ``chain`` on the fine grid (:func:`hold_substeps`), then the second
    difference's weights: sample k sees period k-1 rising and period k falling (triangle weights, half each; sample 0
    sees period 0)."""
    n_sub = hold_substeps(dt, chain)
    m, nj = u.shape
    x = np.repeat(u, n_sub, axis=0)
    for e, p in chain:
        x = e.held_actuator(x, dt / n_sub, ctx, p)
    x = x.reshape(m, n_sub, nj)
    rise = (np.arange(n_sub) + 0.5) / n_sub ** 2
    up = np.einsum("i,kij->kj", rise, x)          # weight rising over a period (sum 1/2)
    down = np.einsum("i,kij->kj", rise[::-1], x)  # falling
    out = np.empty_like(u)
    out[0] = up[0] + down[0]
    out[1:] = up[:-1] + down[1:]
    return out


def align_measurement(model: Model, meas: Measurement) -> Measurement:
    """Check the measurement's joints against the model and reorder its columns to the model's joints."""
    ctx = model.ctx
    meas.check_joints(ctx.joints, ctx.ranges, ctx.name)
    missing = [j for j in ctx.joints if j not in meas.joints]
    if missing:
        raise MeasurementError(f"{meas.source}: the model's joint(s) {missing} have no columns (q_{missing[0]}); "
                               "build the model with joints=<the measured joints> (CLI: automatic)")
    return meas.reordered(ctx.joints)


def central_difference(x: np.ndarray, dt: float, order: int) -> np.ndarray:
    """Central first or second difference along axis 0 (one-sided copies at the ends)."""
    x = np.asarray(x, float)
    out = np.empty_like(x)
    if order == 1:
        out[1:-1] = (x[2:] - x[:-2]) / (2 * dt)
    elif order == 2:
        out[1:-1] = (x[2:] - 2 * x[1:-1] + x[:-2]) / (dt * dt)
    else:
        raise ValueError("order must be 1 or 2")
    out[0], out[-1] = out[1], out[-2]
    return out


class Bundle:
    """Everything the residual needs for one (model, measurement) pair, computed once."""

    def __init__(self, model: Model, meas: Measurement, *, cutoff_hz: float = CUTOFF_HZ,
                 differentiator: str = "butterworth", sg_window_s: float = SG_WINDOW_S,
                 sg_order: int = SG_ORDER, jacobians: bool = True, shift_effects: Sequence[tuple] | None = None):
        meas = align_measurement(model, meas)
        self.model = model
        self.meas = meas
        self.ctx = model.ctx.with_dt(meas.dt)
        self.dt = meas.dt
        self.n = meas.n
        w = int(round(sg_window_s / self.dt)) | 1
        w = max(w, sg_order + 2 + (sg_order % 2 == 0))
        if w % 2 == 0:
            w += 1
        shortest = min(b_ - a for a, b_ in meas.run_bounds)
        if w >= shortest // 4:
            raise MeasurementError(f"{meas.source}: too short for the differentiator ({shortest} samples, "
                                   f"window {w})")
        self.sg_window = w
        self.sg_order = sg_order
        if differentiator not in ("butterworth", "savgol"):
            raise ValueError(f"differentiator must be 'butterworth' or 'savgol', got {differentiator!r}")
        self.differentiator = differentiator
        fs = 1.0 / self.dt
        self.cutoff_hz = float(min(cutoff_hz, 0.4 * fs / 2))
        self._sos = butter(4, self.cutoff_hz, fs=fs, output="sos")
        # one sample of the smoothed residual per filter time scale (for whiteness)
        self.decorrelation = w if differentiator == "savgol" else max(1, int(round(fs / (2 * self.cutoff_hz))))
        self.q_meas = meas.q
        u_cmd = np.ascontiguousarray(command_of(meas), dtype=float)
        self.u_held = u_cmd
        """The logged command as the drive held it, one row per sample period (before the hold weighting)."""
        self.command_timing = command_timing(meas)
        if self.command_timing == "hold":
            # a drive holds each logged command for the sample period while the physics runs on: the central second
            # difference at sample k spans [k-1, k+1] and so sees (u[k-1] + u[k]) / 2 (half a sample of delay)
            u_cmd = self._per_run_static(lambda x: np.concatenate([x[:1], 0.5 * (x[1:] + x[:-1])]), u_cmd,
                                         meas.run_bounds)
        self.u_raw = u_cmd
        self.t = meas.t
        hw = w // 2
        trim = max(hw, int(round(TRIM_S / self.dt)))
        self.runs = meas.run_bounds
        """Sample ranges of the measurement's runs (one for a single run)."""
        self.valid = np.zeros(self.n, bool)
        for a, b_ in self.runs:
            if b_ - a > 2 * trim + 2:
                self.valid[a + trim:b_ - trim] = True
        self._cache: dict = {}
        self.u_smooth = self.smooth(self.u_raw)
        # base model actuator chain (for transmissions' transmitted torque)
        base = [(e, e.values) for e in model.effects]
        u = self.actuated(base)
        self.u_applied = self.smooth(self.u_raw if u is None else u)
        self._set_state(self.q_meas)
        shifters = [(e, p) for e, p in (shift_effects if shift_effects is not None else base)
                    if e.has_hook("id_shift") and getattr(e, "shift_dynamic", True)]
        self.shift0 = np.zeros_like(self.q_meas)
        if shifters:
            for e, p in shifters:
                self.shift0 += e.id_shift(self, p)
            self._set_state(self.q_meas - self.shift0)
        self._jac = jacobians
        self._compute_id(jacobians)

    # ------------------------------------------------------------------ filters
    @property
    def torque_rms(self) -> np.ndarray:
        """RMS of the filtered logged command per joint, on the valid samples [N m]."""
        return np.sqrt(np.mean(self.u_smooth[self.valid] ** 2, axis=0))

    def parameter_scales(self) -> dict[str, np.ndarray]:
        """Each joint's natural size of a parameter kind (:attr:`Param.scale`), for comparing one parameter's
        Jacobian columns across joints in its own units: ``torque`` RMS [N m], ``command`` max |u| [N m],
        ``damping`` torque / RMS speed, ``inertia`` the joint's inertia at the home pose [kg m^2], ``compliance``
        1 / torque."""
        if getattr(self, "_pscales", None) is None:
            v = self.valid
            torque = np.maximum(self.torque_rms, 1e-9)
            self._pscales = {"torque": torque, "command": np.maximum(np.abs(self.u_smooth[v]).max(axis=0), 1e-9),
                             "damping": torque / np.maximum(np.sqrt(np.mean(self.qd[v] ** 2, axis=0)), 1e-6),
                             "inertia": np.array([max(self.ctx.inertia_diag[j], 1e-12) for j in self.ctx.joints]),
                             "compliance": 1.0 / torque}
        return self._pscales

    @property
    def noise_band(self) -> float:
        """White noise keeps ``sqrt(f_c / (f_Nyquist - f_c))`` of its RMS above the cutoff inside the pass band: the
        factor from the torque's high-frequency content (``u - S(u)``) to the noise left in the filtered residual."""
        fs = 1.0 / self.dt
        return math.sqrt(self.cutoff_hz / max(fs / 2 - self.cutoff_hz, 1e-9))

    @staticmethod
    def _per_run_static(fn, x, runs):
        if len(runs) == 1:
            return fn(x)
        out = np.empty_like(x)
        for a, b in runs:
            out[a:b] = fn(x[a:b])
        return out

    def _per_run(self, fn: Callable[[np.ndarray], np.ndarray], x: np.ndarray) -> np.ndarray:
        """``fn`` applied to each run's samples on its own (filters never cross a run boundary)."""
        if len(self.runs) == 1:
            return fn(x)
        out = np.empty_like(np.asarray(x, float))
        for a, b in self.runs:
            out[a:b] = fn(x[a:b])
        return out

    def smooth(self, x: np.ndarray) -> np.ndarray:
        if self.differentiator == "savgol":
            return self._per_run(lambda y: savgol_filter(y, self.sg_window, self.sg_order, deriv=0, axis=0,
                                                         mode="interp"), x)
        return self._per_run(lambda y: sosfiltfilt(self._sos, y, axis=0), x)

    def deriv(self, x: np.ndarray, order: int) -> np.ndarray:
        """``S(D^order x)`` (central differences, then the smoother)."""
        if self.differentiator == "savgol":
            return self._per_run(lambda y: savgol_filter(y, self.sg_window, self.sg_order, deriv=order, delta=self.dt,
                                                         axis=0, mode="interp"), x)
        return self.smooth(self._per_run(lambda y: central_difference(y, self.dt, order), x))

    def _set_state(self, q_lin: np.ndarray) -> None:
        self.q = self.smooth(q_lin)
        self.qd = self.deriv(q_lin, 1)
        self.qdd = self.deriv(q_lin, 2)

    # ------------------------------------------------------------------ inverse dynamics
    def _bare_model(self, edit: Callable | None = None) -> mujoco.MjModel:
        spec = self.ctx.load_spec()
        if edit is not None:
            edit(spec)
        m = spec.compile()
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        return m

    def _inverse(self, m: mujoco.MjModel, jac: bool = False):
        d = mujoco.MjData(m)
        ctx = self.ctx
        n, nj = self.q.shape
        dofs, qadr = ctx.dofs, ctx.qadr
        base = ctx.home_full[:m.nq].copy()
        out = np.empty((n, nj))
        if jac:
            nv = m.nv
            A, B, C = np.zeros((nv, nv)), np.zeros((nv, nv)), np.zeros((nv, nv))
            Dq, Dv, M = np.empty((n, nj, nj)), np.empty((n, nj, nj)), np.empty((n, nj, nj))
            sub = np.ix_(dofs, dofs)
        d.qpos[:] = base
        q, qd, qdd = self.q, self.qd, self.qdd
        for k in range(n):
            d.qpos[qadr] = q[k]
            d.qvel[dofs] = qd[k]
            d.qacc[dofs] = qdd[k]
            if jac:
                mujoco.mjd_inverseFD(m, d, 1e-6, False, A, B, C, None, None, None, None)
                # mjd_inverseFD returns transposed Jacobians: A[i, j] = d f_j / d q_i
                Dq[k] = A[sub].T
                Dv[k] = B[sub].T
                M[k] = C[sub].T
            else:
                mujoco.mj_inverse(m, d)
            out[k] = d.qfrc_inverse[dofs]
        if jac:
            return out, Dq, Dv, M
        return out

    def _compute_id(self, jac: bool) -> None:
        m = self._bare_model()
        self._m_bare = m
        if jac:
            self.tau_rigid, self.Dq, self.Dv, self.M = self._inverse(m, jac=True)
        else:
            self.tau_rigid = self._inverse(m)
            self.Dq = self.Dv = self.M = None
        self.tau0 = self.tau_rigid
        self.stuck = (np.abs(self.qd) < STICK_VELOCITY_RAD_S) | self._encoder_still()
        self.coarse = self._encoder_creeping()
        """Samples where a joint creeps a few encoder counts per filter window: the staircase of a coarse encoder
        makes its filtered acceleration there an artifact (left out of every fit and score)."""
        self.valid = self.valid & ~self.coarse.any(axis=1)
        if not self.valid.any():
            raise MeasurementError(f"{meas.source}: no usable samples: every sample is within {TRIM_S:g} s of a run's "
                                   "end or a joint creeps a few encoder counts there; log longer or faster motion")
        fl = self.ctx.mjcf_frictionloss
        self.mjcf_dry = (fl * np.sign(self.qd), np.broadcast_to(fl, self.qd.shape)) if np.any(fl > 0) else None

    CREEP_COUNTS = 6
    """A joint that moves at least 2 and fewer than 6 encoder counts within one filter time scale (``fs / (2 f_c)``
    samples each side) creeps: its measured position is a sparse staircase there."""

    def _encoder_creeping(self) -> np.ndarray:
        from scipy.ndimage import maximum_filter1d, minimum_filter1d

        q = self.q_meas
        dq = np.abs(np.diff(q, axis=0))
        res = np.array([float(np.min(c[c > 1e-12])) if np.any(c > 1e-12) else 0.0 for c in dq.T])
        k = 2 * max(1, self.decorrelation) + 1
        ptp = maximum_filter1d(q, k, axis=0) - minimum_filter1d(q, k, axis=0)
        counts = ptp / np.maximum(res, 1e-300)
        # moving, not dithering: a joint held still whose encoder flickers over a few counts is at rest
        moving = np.abs(self.qd) > STICK_VELOCITY_RAD_S
        return (res > 0) & moving & (counts >= 2 - 1e-9) & (counts < self.CREEP_COUNTS)

    def _encoder_still(self, half_window: int = 3, quanta: float = 1.5) -> np.ndarray:
        """Samples where the raw encoder moved at most 1.5 counts within +-3 samples (a stuck joint)."""
        from scipy.ndimage import maximum_filter1d, minimum_filter1d

        q = self.q_meas
        dq = np.abs(np.diff(q, axis=0))
        res = np.array([float(np.min(c[c > 1e-12])) if np.any(c > 1e-12) else 0.0 for c in dq.T])
        k = 2 * half_window + 1
        ptp = maximum_filter1d(q, k, axis=0) - minimum_filter1d(q, k, axis=0)
        return ptp <= quanta * res

    def ensure_jacobians(self) -> None:
        if self.Dq is None:
            self._compute_id(True)

    def id_delta(self, key, edit: Callable) -> np.ndarray:
        """``ID(edited model) - ID(bare model)`` along the bundle's states (cached by ``key``)."""
        if key not in self._cache:
            m2 = self._bare_model(edit)
            if m2.nq != self._m_bare.nq:
                raise ValueError(f"id_delta edit {key!r} changed the number of joints")
            self._cache[key] = self._inverse(m2) - self.tau_rigid
        return self._cache[key]

    # ------------------------------------------------------------------ actuators
    def actuated(self, active: Sequence[tuple[Effect, dict]]) -> np.ndarray | None:
        """The torque the actuator effects of ``active`` (model order) apply, as the central second difference at
        each sample sees it, unfiltered ``(n, nj)`` [N m]; ``None`` when ``active`` has none.

        With a held command (``command_timing`` "hold") and every effect of the chain exact for one
        (``held_actuator``), the chain runs on a grid finer than the log (:func:`hold_substeps`), and sample k
        weights the two periods around it as the second difference does (a triangle: for a plain held command
        this is ``(u[k-1] + u[k]) / 2``), so a lag or a delay of a fraction of a period keeps its true shape. Else
        (per-step commands, or a user effect with only ``id_actuator``) the chain acts on :attr:`u_raw`."""
        chain = [(e, p) for e, p in active if e.has_hook("id_actuator") or e.has_hook("held_actuator")]
        if not chain:
            return None
        if self.command_timing == "hold" and all(e.has_hook("held_actuator") for e, _ in chain):
            return self._per_run(lambda x: _held_chain(x, chain, self.dt, self.ctx), self.u_held)
        u = self.u_raw
        for e, p in chain:
            u = e.id_actuator(u, self, p)
        return u

    # ------------------------------------------------------------------ residual
    def residual(self, active: Sequence[tuple[Effect, dict]]) -> np.ndarray:
        """``S(A(u)) - tau_model`` for effects with parameter dicts ``active`` (model order), ``(n, nj)``."""
        u = self.actuated(active)
        applied = self.u_smooth if u is None else self.smooth(u)
        model = self.tau0.copy()
        shift = None
        static = None
        moving = bound = None
        if self.mjcf_dry is not None:
            moving, bound = self.mjcf_dry[0].copy(), self.mjcf_dry[1].copy()
        for e, p in active:
            t = e.id_torque(self, p)
            if t is not None:
                model += t
            s = e.id_shift(self, p)
            if s is not None:
                if getattr(e, "shift_dynamic", True):
                    shift = s if shift is None else shift + s
                else:
                    static = s if static is None else static + s
            dry = e.dry_friction(self, p)
            if dry is not None:
                moving = dry[0] if moving is None else moving + dry[0]
                bound = dry[1] if bound is None else bound + dry[1]
        if shift is not None or self.shift0.any():
            ds = (shift if shift is not None else 0.0) - self.shift0
            if np.any(ds):
                model -= self.linear_shift(ds)
        if static is not None:
            model -= self.linear_shift(static, dynamic=False)
        for e, p in active:  # a gain between command and joint: the model's torque taken back to the command
            sc = e.id_model_scale(self, p)
            if sc is not None:
                model = model * sc
                if moving is not None:
                    moving, bound = moving * sc, bound * sc
        r = applied - model
        if moving is not None:
            # sliding: the law; at rest: stiction takes up any imbalance within +-bound
            # (the law goes through the same smoother as the torque: its step at a reversal is blurred alike)
            r = r - self.smooth(np.where(self.stuck, np.clip(r, -bound, bound), moving))
        return r

    def linear_shift(self, ds: np.ndarray, dynamic: bool = True) -> np.ndarray:
        """First-order change of ``ID`` for a state shift ``ds`` (n, nj): Dq ds + Dv ds' + M ds''
        (``dynamic=False``: the position term only)."""
        self.ensure_jacobians()
        out = np.einsum("kij,kj->ki", self.Dq, ds)
        if dynamic and np.ptp(ds, axis=0).max() > 0:
            out += np.einsum("kij,kj->ki", self.Dv, self.deriv(ds, 1))
            out += np.einsum("kij,kj->ki", self.M, self.deriv(ds, 2))
        return out

    def joint_residual(self, effect: Effect | None, p: dict | None, col: int) -> np.ndarray:
        """Residual of one joint on the samples being fitted (``guess_mask``, set by the fit; else
        the valid ones), base model plus (optionally) ``effect``. For ``initial_guess`` hooks."""
        active = [(e, e.values) for e in self.model.effects]
        if effect is not None:
            active.append((effect, p))
        mask = self.guess_mask if getattr(self, "guess_mask", None) is not None else self.valid
        return self.residual(active)[mask, col]

    def base_residual(self) -> np.ndarray:
        if "base_residual" not in self._cache:
            self._cache["base_residual"] = self.residual([(e, e.values) for e in self.model.effects])
        return self._cache["base_residual"]

    def fit_rows(self, mask: np.ndarray) -> np.ndarray:
        """``mask`` thinned to one sample in ``stride`` for fitting: the smoothed residual carries
        nothing above ``cutoff_hz``, so samples closer than 1 / (8 cutoff) add cost, not information."""
        stride = max(1, int(1.0 / (8 * self.cutoff_hz * self.dt)))
        out = np.zeros_like(mask)
        out[::stride] = mask[::stride]
        return out

    # ------------------------------------------------------------------ split
    def split(self, block_s: float = BLOCK_S, every: int = 3) -> tuple[np.ndarray, np.ndarray]:
        """(train, test) boolean masks over samples: 1 s blocks, every third held out; with several runs,
        whole runs are held out (every third run, the last of two)."""
        held = self.heldout_runs(every)
        if held:
            ri = self.meas.run_index()
            test = np.isin(ri, held) & self.valid
            return self.valid & ~test, test
        return self.fold(every - 1, block_s, every)

    def fold(self, k: int, block_s: float = BLOCK_S, every: int = 3) -> tuple[np.ndarray, np.ndarray]:
        """(train, test) of fold ``k`` of a single run's ``every``-fold block split: the ``block_s`` blocks whose
        index is ``k`` modulo ``every`` held out. Fold ``every - 1`` is :meth:`split`'s; the folds together hold out
        every valid sample once (cross-validation)."""
        if not 0 <= k < every:
            raise ValueError(f"fold {k} of {every}: k must be in 0..{every - 1}")
        blk = np.floor((self.t - self.t[0]) / block_s).astype(int)
        test = (blk % every == k) & self.valid
        return self.valid & ~test, test

    def heldout_runs(self, every: int = 3) -> list[int]:
        """Indices of the runs held out whole (empty for a single run): every ``every``-th run, at least one."""
        n = len(self.runs)
        if n < 2:
            return []
        return [k for k in range(n) if k % every == every - 1] or [n - 1]

    def blocks(self, mask: np.ndarray, block_s: float = BLOCK_S) -> list[np.ndarray]:
        """``mask`` cut into the 1 s blocks of :meth:`split` (blocks never span two runs)."""
        ri = self.meas.run_index()
        blk = np.floor((self.t - self.t[0]) / block_s).astype(int) * (len(self.runs) + 1) + ri
        return [mask & (blk == k) for k in np.unique(blk[mask])]
