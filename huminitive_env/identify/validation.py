"""Checks that keep a candidate effect honest before it is accepted.

The inverse-dynamics residual (``diagnose``'s score) can be gamed by effects that change its
reference signal (an actuator effect clips or delays the command it compares with) or that
absorb structure they do not explain. Three independent checks guard the selection:

* :func:`null_in_interval` -- a fitted parameter whose 95 % interval contains its "no effect"
  value (``Param.null``: 0 for most, 1 for a gain, "above every command" for a saturation
  limit) is no evidence for the effect.
* :func:`simulation_error` -- the **simulation-based held-out metric**: the logged command
  replayed open loop through the model on short multiple-shooting windows, each started from
  the measured (filtered) state, on the held-out blocks; the error is the joint motion within
  each window [rad or m]. Changing the reference signal cannot improve it: a model whose
  actuator clips a 5 N m command to 0.02 N m does not move.
* :func:`drift` -- the accepted effect refitted on consecutive windows of the log; parameters
  that move beyond their intervals from the first window to the last mean a time-varying
  effect (warm-up friction, wear) that no stationary library effect describes.

:func:`noise_floors` gives the per-joint floors the ladder uses to judge whether a joint
"rose": the torque noise left inside the filter's pass band and the encoder/position noise.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from typing import Sequence

import mujoco
import numpy as np

from huminitive_env.identify.effects import Effect

__all__ = ["null_in_interval", "simulation_error", "SimError", "noise_floors", "drift", "significant_rises",
           "direction_asymmetry", "SIM_WINDOW_S",
           "SIM_CHECKED_KINDS", "SIM_REFUTED_KINDS"]

SIM_WINDOW_S = 0.25
"""Length of the multiple-shooting windows of the simulation-based metric [s]."""
SIM_CHECKED_KINDS = ("actuator", "sensor", "transmission", "user")
"""Effect kinds that must also lower the simulation-based held-out error to be accepted."""
SIM_REFUTED_KINDS = ("friction",)
"""Effect kinds rejected when the simulation-based held-out error clearly rises with them
(``diagnose.SIM_REFUTE_RATIO``): in the residual a joint at rest takes any friction torque up to the law's bound
(stiction), so a law whose moving part can vanish (a Stribeck peak with a fast decay) explains every small residual
at rest and at creeping speed. On clean benchmark data logged at 1 kHz with a 2^12-2^13-count encoder (tuning seeds),
the PID's quantisation chatter at rest and the staircase at low speed gave Stribeck friction delta BIC -588 and
Coulomb -140; simulated, their held-out mean squared errors were 2.3 and 249 times those of no friction, while on the
single-effect Coulomb and Stribeck cases of tuning seeds 0-1 the true law simulated closer (0.0003-0.89). Not "must
improve", as for actuators: on a tuning case with a rotor inertia hidden as well, the true Coulomb law alone
simulated 1.16 times worse than none (the missing inertia dominates the open-loop windows)."""
SATURATION_ACTIVE_FRACTION = 0.01
"""A saturation limit counts as an effect only if at least 1 % of the commands exceed it."""


def null_in_interval(e: Effect, intervals: dict, ctx, u: np.ndarray | None = None,
                     joints: Sequence[str] | None = None) -> tuple[bool, list[str]]:
    """Does every interval of ``e`` (on ``joints``, default its own) contain the no-effect value?

    Returns ``(all_null, notes)``: ``all_null`` is True when no parameter with a defined
    no-effect value (``Param.null`` not None) has an interval that excludes it; an
    unidentifiable parameter (interval ``None``) counts as containing it. A saturation-like
    limit (``null = inf``) contains "no effect" when its interval reaches the level that all
    but :data:`SATURATION_ACTIVE_FRACTION` of the joint's commands ``u`` stay below (pass the commands as the drive
    received them, ``Bundle.u_held``: the hold mean the residual uses averages adjacent commands and understates
    their peaks).
    ``notes`` name the parameters that contain it.
    """
    js = set(joints) if joints else set(e.joints)
    names = list(ctx.joints)
    checked, excluded, notes = 0, 0, []
    for p in e.params:
        null = getattr(p, "null", 0.0)
        if null is None:
            continue
        iv = intervals.get(p.name)
        if p.per_joint:
            pairs = [(j, iv.get(j) if isinstance(iv, dict) else None) for j in e.joints if j in js]
        else:
            pairs = [(None, iv)]
        for j, ci in pairs:
            if math.isinf(null):
                if j is None or u is None:
                    continue
                nv = float(np.quantile(np.abs(u[:, names.index(j)]), 1.0 - SATURATION_ACTIVE_FRACTION))
            else:
                nv = float(null)
            checked += 1
            label = f"{p.name}[{j}]" if j else p.name
            if ci is None:
                notes.append(f"{label} not identifiable")
                continue
            lo, hi = ci
            contains = hi >= nv if math.isinf(null) else lo <= nv <= hi
            if contains and math.isinf(null):
                notes.append(f"{label} interval [{lo:.4g}, {hi:.4g}] {p.unit} reaches {nv:.4g} {p.unit}, above "
                             f"{100 * (1 - SATURATION_ACTIVE_FRACTION):g} % of the commands: it may clip fewer than "
                             f"{100 * SATURATION_ACTIVE_FRACTION:g} % of them (no effect)")
            elif contains:
                notes.append(f"{label} interval [{lo:.4g}, {hi:.4g}] {p.unit} contains the no-effect value {nv:.4g}")
            else:
                excluded += 1
    return (checked > 0 and excluded == 0), notes


_TINY = 1e-300  # [rad^2] a window's mean squared error below this counts as this (log of zero)


@dataclass
class SimError:
    """Simulation-based held-out error of one model: per-joint RMS of the windowed motion error."""

    rmse: np.ndarray
    """Per joint [rad, or m for a slide joint]: the RMS error of the median window (robust to the few windows whose
    open-loop motion runs away); inf where the simulation diverged."""
    windows: int
    joints: tuple
    diverged: bool = False
    per_window: np.ndarray | None = None
    """Mean squared error of each window ``(windows, n_joints)`` (for paired comparisons)."""

    @property
    def window_gm_rmse(self) -> np.ndarray:
        """Per joint [rad, or m]: the geometric mean over the windows of each window's RMS error. Every window counts
        alike (an effect met in a few windows shows, one run-away window does not decide it), and the ratio of two
        models' values squared is :func:`window_ratio`'s per-joint term, so steps compared through it stay
        consistent."""
        if self.per_window is None or not len(self.per_window):
            return np.array(self.rmse, float)
        pw = np.asarray(self.per_window, float)
        if not np.all(np.isfinite(pw)):
            return np.full(pw.shape[1], np.inf)
        return np.sqrt(np.exp(np.mean(np.log(np.maximum(pw, _TINY)), axis=0)))

    def as_dict(self) -> dict:
        gm = self.window_gm_rmse
        return {"rmse": {j: (float(x) if np.isfinite(x) else None) for j, x in zip(self.joints, self.rmse)},
                "window_gm_rmse": {j: (float(x) if np.isfinite(x) else None) for j, x in zip(self.joints, gm)},
                "windows": self.windows, "diverged": self.diverged}


def simulation_error(model, b, mask: np.ndarray, window_s: float = SIM_WINDOW_S,
                     max_windows: int | None = 60) -> SimError:
    """Open-loop multiple-shooting error of ``model`` on the windows that lie inside ``mask``.

    Uses the bundle ``b`` (any model's bundle on the same measurement) for the filtered
    starting states; ``model``'s own sensor effects map them to its true state. ``max_windows``
    evenly spaced windows at most (the metric's cost grows with them, its information slowly).
    """
    from huminitive_env.identify.residual import command_of
    from huminitive_env.identify.sim import Plant

    meas = b.meas
    u = command_of(meas)
    n, nj = meas.q.shape
    w = max(2, int(round(window_s / meas.dt)))
    starts = [k for k in range(0, n - w + 1, w) if mask[k] and mask[k + w - 1]]
    if max_windows is not None and len(starts) > max_windows:
        pick = np.linspace(0, len(starts) - 1, max_windows).round().astype(int)
        starts = [starts[i] for i in np.unique(pick)]
    if not starts:
        return SimError(rmse=np.full(nj, np.nan), windows=0, joints=tuple(b.ctx.joints))
    plant = Plant(model, meas.dt)
    from huminitive_env.identify.compare import transmission_shift

    shift = transmission_shift(model, b)
    with _captured_mujoco_warnings() as warned:
        out = _run_windows(plant, u, starts, w, b, meas, nj, shift)
    if warned:
        out.diverged = True
        out.rmse = np.full(nj, np.inf)
    return out


@contextlib.contextmanager
def _captured_mujoco_warnings():
    """Collect MuJoCo's warnings (a candidate model that goes unstable) instead of letting MuJoCo write
    MUJOCO_LOG.TXT into the user's working directory; the previous handler is restored."""
    msgs: list[str] = []
    old = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(msgs.append)
    try:
        yield msgs
    finally:
        mujoco.set_mju_user_warning(old)


def _run_windows(plant, u, starts, w, b, meas, nj, shift=None) -> "SimError":
    from huminitive_env.identify.compare import _window

    sse = np.zeros(nj)
    cnt = 0
    diverged = False
    per = []
    for k0 in starts:
        try:
            rec = _window(plant, u, k0, w, 60, b, shift)
        except (FloatingPointError, ValueError):
            diverged = True
            break
        err = (rec - rec[0]) - (meas.q[k0:k0 + w] - meas.q[k0])
        if not np.all(np.isfinite(err)):
            diverged = True
            break
        sse += np.sum(err ** 2, axis=0)
        per.append(np.mean(err ** 2, axis=0))
        cnt += w
    if diverged:
        return SimError(rmse=np.full(nj, np.inf), windows=len(starts), joints=tuple(b.ctx.joints), diverged=True)
    per = np.array(per)
    # the median window: a few windows where the open-loop motion runs away (an unstable joint, a range limit the
    # real robot met) must not decide the metric
    return SimError(rmse=np.sqrt(np.median(per, axis=0)), windows=len(starts), joints=tuple(b.ctx.joints),
                    per_window=per)


def window_ratio(base: SimError, new: SimError) -> float:
    """The simulated held-out error of ``new`` relative to ``base``: per joint the geometric mean over the windows of
    the paired ratio of mean squared errors, then the mean over joints. Each window counts alike, so an effect that acts
    on a few windows only (a torque limit met at the peaks of the excitation) shows, where the median window would
    not move; a window that runs away in both models (ratio near 1) does not decide it."""
    if base.per_window is None or new.per_window is None or len(base.per_window) != len(new.per_window):
        ok_j = np.isfinite(base.rmse) & (base.rmse > 0)
        return float(np.mean((new.rmse[ok_j] / base.rmse[ok_j]) ** 2)) if ok_j.any() else np.inf
    gb, gn = base.window_gm_rmse, new.window_gm_rmse
    if not (np.all(np.isfinite(gn)) and np.all(np.isfinite(gb))):
        return np.inf
    ok_j = np.asarray(base.per_window).min(axis=0) > _TINY
    if not ok_j.any():
        return np.inf
    return float(np.mean((gn[ok_j] / gb[ok_j]) ** 2))


def significant_rises(before: np.ndarray, after: np.ndarray, floor: np.ndarray, rel: float = 0.02,
                      z: float = 2.0) -> list[int]:
    """Joints whose error rises from ``before`` to ``after`` beyond its floor.

    ``before``/``after`` are per-segment mean squared errors ``(segments, n_joints)`` on the same
    segments (windows or blocks). A joint rises when its median segment's RMS grows by more than ``rel`` plus
    ``floor`` (the measurement noise floor, same unit) **and** the segments agree: more of them got worse than
    better by ``z`` standard deviations of a fair coin (a sign test, robust to a few run-away segments).
    """
    out = []
    for j in range(before.shape[1]):
        r0 = math.sqrt(float(np.median(before[:, j])))
        r1 = math.sqrt(float(np.median(after[:, j])))
        if not np.isfinite(r1):
            out.append(j)
            continue
        if r1 <= r0 * (1 + rel) + floor[j]:
            continue
        d = after[:, j] - before[:, j]
        n = int(np.count_nonzero(d))
        worse = int(np.count_nonzero(d > 0))
        if n and worse - n / 2 > z * math.sqrt(n) / 2:
            out.append(j)
    return out


def noise_floors(b, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint noise floors ``(torque [N m], position [rad])`` on ``mask``.

    Torque: the RMS of the command's content above the filter's cutoff, scaled to the pass
    band (white noise: ``sqrt(f_c / (f_Nyquist - f_c))``), i.e. what noise alone leaves in the
    filtered residual. Position: the RMS of the measured position's content above the cutoff
    (encoder quantisation and noise), the least a simulated trajectory can differ by.
    """
    band = b.noise_band
    hf_u = (b.u_raw - b.u_smooth)[mask]
    hf_q = (b.q_meas - b.smooth(b.q_meas))[mask]
    return np.sqrt(np.mean(hf_u ** 2, axis=0)) * band, np.sqrt(np.mean(hf_q ** 2, axis=0))


@dataclass
class DriftReport:
    drifting: list = field(default_factory=list)
    """``{parameter, joint, first, last, change_frac, ci95_first, ci95_last, unit}`` per drifting parameter."""
    windows: int = 0
    estimates: dict = field(default_factory=dict)
    """``"param[joint]" -> [value per window]``."""
    text: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return {"drifting": self.drifting, "windows": self.windows, "estimates": self.estimates, "text": self.text}


DRIFT_MIN_CHANGE = 0.25
"""A parameter drifts when it changes by more than 25 % (relative) from the first window to the last ..."""
DRIFT_Z = 3.0
"""... the later half of the windows differs from the earlier half by more than 3 combined standard errors ..."""
DRIFT_TREND = 0.9
"""... and the window estimates follow the window index (|correlation| >= 0.9): a trend, not one odd window."""


def drift(b, effect: Effect, fixed: Sequence[Effect], train: np.ndarray, weights: np.ndarray, *,
          windows: int = 5, joints: Sequence[str] | None = None, max_nfev: int = 30,
          robust: dict | None = None) -> DriftReport:
    """Refit ``effect`` (others ``fixed``) on ``windows`` consecutive parts of the training samples.

    A parameter (on ``joints``, default the effect's) drifts when its first and last window
    estimates differ by more than :data:`DRIFT_MIN_CHANGE` (relative), the later half of the
    windows differs from the earlier half by :data:`DRIFT_Z` combined standard errors, and the
    estimates follow the window index (:data:`DRIFT_TREND`).
    """
    from huminitive_env.identify.fitting import fit_effects

    idx = np.flatnonzero(train)
    rep = DriftReport(windows=windows)
    if len(idx) < windows * 50:
        return rep
    t = b.t
    edges = np.linspace(t[idx[0]], t[idx[-1]] + 1e-12, windows + 1)
    per_win = []
    for k in range(windows):
        m = train & (t >= edges[k]) & (t < edges[k + 1])
        if int(b.fit_rows(m).sum()) < 20 * max(1, len(effect.theta())):
            return rep  # a window too short to fit on: no drift verdict
        try:
            f = fit_effects(b, [effect], fixed, b.fit_rows(m), weights, order=list(fixed) + [effect],
                            max_nfev=max_nfev, init="current", robust=robust)
        except (ValueError, np.linalg.LinAlgError):
            return rep
        per_win.append(f)
    js = set(joints) if joints else set(effect.joints)
    k = 0
    for p in effect.params:
        for i, j in enumerate(effect.value_joints(p)):
            vals = np.array([float(np.atleast_1d(f.theta)[k]) for f in per_win])
            sds = np.array([float(f.std[k]) for f in per_win])
            k += 1
            if j is not None and j not in js:
                continue
            key = f"{p.name}[{j}]" if j else p.name
            rep.estimates[key] = vals.tolist()
            if getattr(p, "null", 0.0) is None or not np.all(np.isfinite(sds)):
                continue
            first, last = vals[0], vals[-1]
            ref = max(abs(first), abs(last), 1e-12)
            change = (last - first) / ref
            h = max(1, len(vals) // 2)
            a, c = vals[:h].mean(), vals[-h:].mean()
            se = math.hypot(float(np.sqrt(np.sum(sds[:h] ** 2))) / h, float(np.sqrt(np.sum(sds[-h:] ** 2))) / h)
            z = abs(c - a) / max(se, 1e-300)
            idx_w = np.arange(len(vals), dtype=float)
            trend = float(np.corrcoef(idx_w, vals)[0, 1]) if np.ptp(vals) > 0 else 0.0
            if abs(change) > DRIFT_MIN_CHANGE and z > DRIFT_Z and abs(trend) >= DRIFT_TREND:
                frac = (last - first) / max(abs(first), 1e-12)
                rep.drifting.append({"parameter": p.name, "joint": j or "all", "first": float(first),
                                     "last": float(last), "change_frac": float(frac),
                                     "ci95_first": float(1.96 * sds[0]), "ci95_last": float(1.96 * sds[-1]),
                                     "unit": p.unit})
                verb = "rises" if last > first else "falls"
                rep.text.append(f"{effect.name}.{p.name} on {j or 'all joints'} {verb} {100 * abs(frac):.0f} % over "
                                f"the log ({first:.4g} -> {last:.4g} {p.unit} from the first to the last of "
                                f"{windows} windows; 95 % +-{1.96 * sds[0]:.2g} / +-{1.96 * sds[-1]:.2g})")
    return rep


ASYMMETRY_MIN_FRAC = 0.2
"""Friction counts as direction-dependent when, after the fitted friction effect, the residual while sliding keeps a
constant of at least 20 % of the fitted dry friction (and 4 standard errors): F+ != F-."""


def direction_asymmetry(b, residual: np.ndarray, effect: Effect, mask: np.ndarray,
                        moving_rad_s: float = 0.05) -> list[dict]:
    """Is the dry friction that ``effect`` fitted the same in both directions?

    After the fit, a direction-dependent friction ``F+ != F-`` leaves ``(F+ - F-) / 2`` as a constant residual
    while the joint slides (either way): the mean residual on the sliding samples of ``mask``, against its
    standard error (autocorrelation-corrected). Returns one row per joint where it exceeds
    :data:`ASYMMETRY_MIN_FRAC` of the fitted dry friction and 4 standard errors: ``{joint, forward_nm,
    backward_nm, text}``. (A drive's constant torque bias looks the same while sliding; at rest stiction hides
    either, so the sentence names both.)
    """
    from huminitive_env.identify.fitting import integrated_time

    out = []
    names = list(b.ctx.joints)
    vals = effect.values
    level = None
    for key in ("torque_nm", "peak_nm"):
        if key in vals:
            level = np.atleast_1d(vals[key])
            break
    if level is None:
        return out
    for j, F in zip(effect.joints, level):
        i = names.index(j)
        m = mask & (np.abs(b.qd[:, i]) > moving_rad_s)
        if m.sum() < 50 or F <= 0:
            continue
        r = residual[m, i]
        tau = integrated_time(r[:, None])
        se = float(np.std(r)) * math.sqrt(tau / len(r))
        c = float(np.mean(r))
        if abs(c) >= ASYMMETRY_MIN_FRAC * F and abs(c) > 4 * se:
            # residual = measured - model: the drive supplied c more than the model needs, in both directions
            fwd, bwd = F + c, F - c
            fwd, bwd = float(fwd), float(bwd)
            out.append({"joint": j, "forward_nm": fwd, "backward_nm": bwd, "constant_nm": c,
                        "text": (f"friction on {j} is asymmetric: {fwd:.3g} N m moving forward, {bwd:.3g} N m moving "
                                 f"backward (after {effect.name} a constant {c:+.3g} N m remains while sliding either "
                                 "way: direction-dependent friction, or a constant drive torque bias)")})
    return out
