"""Add an effect, refit, and watch the error fall (the ``fit`` step and the ladder).

:func:`fit` adds effects to a model (by name or instance) and fits their parameters on the
training blocks of the inverse-dynamics residual (optionally also the model's existing
parameters, ``refit_existing=True``). Effects that shift the state (sensor offset,
elasticity) are refitted once more on a bundle re-linearised at the fitted values.
:func:`ladder` scores a sequence of models (nominal -> +effect 1 -> +effect 2 ...) on the
held-out blocks; :func:`identify_loop` runs diagnose -> add the best -> refit until no
candidate is accepted. The identified model is saved with :meth:`Model.save`; it loads with
:meth:`Model.load`, simulates with :class:`~huminitive_env.identify.sim.Plant`, and gives
:class:`~huminitive_env.params.ArmParams` for ``ArmSim``/``Huminitive-PickPlace-v0``
(:meth:`Model.arm_params`) and an MJCF with the structural effects (:meth:`Model.to_mjcf`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from huminitive_env.identify.compare import closed_loop_replay, metrics
from huminitive_env.identify.diagnose import Diagnosis, diagnose
from huminitive_env.identify.effects import Effect, get_effect
from huminitive_env.identify.fitting import FitResult, fit_effects, on_single_blas_thread, robust_loss
from huminitive_env.identify.io import Measurement
from huminitive_env.identify.model import Model
from huminitive_env.identify.residual import BLOCK_S, Bundle, require_split
from huminitive_env.identify.validation import SIM_WINDOW_S, noise_floors, significant_rises, simulation_error

__all__ = ["FitOutcome", "fit", "ladder", "ladder_step", "step_verdict", "identify_loop", "LadderStep", "LoopResult",
           "refine_rollout"]


@dataclass
class FitOutcome:
    model: Model
    result: FitResult
    added: list[str]
    seconds: float
    bundle: Bundle | None = field(default=None, repr=False)

    def parameters(self) -> list[dict]:
        """Rows ``{effect, parameter, joint, value, ci95: [lo, hi] | None, unit}``."""
        rows = []
        ints = self.result.intervals()
        partners = {n: [m for m in g if m != n] for g in self.result.collinear for n in g}
        for e in self.result.effects:
            for p in e.params:
                vals = np.atleast_1d(e.values[p.name])
                js = e.joints if p.per_joint else ["all"]
                for j, v in zip(js, vals):
                    ci = ints[e.name][p.name][j] if p.per_joint else ints[e.name][p.name]
                    row = {"effect": e.name, "parameter": p.name, "joint": j, "value": float(v), "ci95": ci,
                           "unit": p.unit}
                    key = f"{e.name}.{p.name}[{j}]" if p.per_joint else f"{e.name}.{p.name}"
                    if key in partners:
                        row["collinear_with"] = partners[key]
                    rows.append(row)
        return rows


def _as_effect(x, ctx) -> Effect:
    if isinstance(x, Effect):
        return x.bind(ctx.joints)
    if isinstance(x, type) and issubclass(x, Effect):
        return x.on_model(ctx)
    name, _, js = str(x).partition("@")
    return get_effect(name).on_model(ctx, js.split("+") if js else None)


@on_single_blas_thread
def fit(meas: Measurement, model: Model, add: Sequence = (), *, refit_existing: bool = False,
        bundle: Bundle | None = None, max_nfev: int = 80, relinearise: bool = True, loss: str = "auto") -> FitOutcome:
    """Fit ``add`` (names like ``"coulomb"`` / ``"coulomb@elbow+wrist"`` or Effect instances/classes)
    on top of ``model``; returns the new model with fitted values."""
    t0 = time.perf_counter()
    new = [_as_effect(x, model.ctx) for x in add]
    b = bundle or Bundle(model, meas)
    train, _ = b.split()
    require_split(b, train, b.split()[1])
    rows = b.fit_rows(train)
    base_r = b.base_residual()
    rms = np.sqrt(np.mean(base_r[train] ** 2, axis=0))
    w = 1.0 / np.maximum(rms, 1e-9 * max(float(rms.max()), 1e-12))
    free = (list(model.effects) if refit_existing else []) + new
    fixed = [] if refit_existing else list(model.effects)
    order = list(model.effects) + new
    robust = robust_loss(base_r[rows] * w, (b.u_raw - b.u_smooth)[rows], loss, noise_band=b.noise_band, weights=w,
                         torque_rms=b.torque_rms)
    res = fit_effects(b, free, fixed, rows, w, order=order, max_nfev=max_nfev, robust=robust)
    fitted = dict(zip([id(e) for e in free], res.effects))
    effects = [fitted.get(id(e), e) for e in order]
    out_model = model.with_effects(effects, name=model.name)
    shifty = any(e.has_hook("id_shift") and getattr(e, "shift_dynamic", True) for e in res.effects)
    if relinearise and shifty:
        b2 = Bundle(out_model, meas)
        free2 = [e for e in out_model.effects if any(e is f for f in res.effects)]
        fixed2 = [e for e in out_model.effects if not any(e is f for f in res.effects)]
        res = fit_effects(b2, free2, fixed2, b2.fit_rows(train), w, order=out_model.effects, max_nfev=max_nfev,
                          init="current", robust=robust)
        fitted = dict(zip([id(e) for e in free2], res.effects))
        out_model = out_model.with_effects([fitted.get(id(e), e) for e in out_model.effects], name=model.name)
        b = b2
    return FitOutcome(model=out_model, result=res, added=[e.name for e in new], seconds=time.perf_counter() - t0,
                      bundle=None)


@dataclass
class LadderStep:
    """One model of the ladder, scored on the held-out blocks.

    ``heldout_rmse`` [N m] is the inverse-dynamics residual's RMS; ``heldout_fit_percent`` is
    ``100 (1 - ||r|| / ||S(u) - mean||)`` against the filtered **measured command** ``S(u)``,
    which no step changes (an actuator effect changes what the model is compared with, not this
    reference), so fit % and RMSE always move together. ``heldout_sim_rmse`` [rad, m for slide
    joints] is the simulation-based error: the command replayed open loop on
    :data:`~huminitive_env.identify.validation.SIM_WINDOW_S` windows from the measured state.
    """

    label: str
    model: Model
    heldout_fit_percent: dict
    heldout_rmse: dict
    closed_loop_fit_percent: dict | None = None
    mean_heldout_fit_percent: float = 0.0
    heldout_sim_rmse: dict | None = None
    heldout_sim_window_gm_rmse: dict | None = None
    """Per joint [rad, m for slide joints]: geometric mean over the held-out windows of each window's RMS motion
    error (:attr:`~huminitive_env.identify.validation.SimError.window_gm_rmse`); the simulated error the ladder
    keeps a step by, as ``diagnose``'s simulation check does."""
    kept: bool = True
    note: str = ""
    tau_blocks: np.ndarray | None = field(default=None, repr=False)
    """Mean squared torque residual per held-out block ``(blocks, n_joints)`` (paired comparisons)."""
    sim_windows: np.ndarray | None = field(default=None, repr=False)
    """Mean squared simulated motion error per held-out window ``(windows, n_joints)``."""

    @property
    def sim_error_kept_by(self) -> dict | None:
        """Per joint [rad]: the simulated held-out error the ladder keeps this step by (the geometric mean over the
        windows; the median window's when only that is known)."""
        return self.heldout_sim_window_gm_rmse or self.heldout_sim_rmse

    def as_dict(self) -> dict:
        return {"label": self.label, "model": self.model.describe(), "heldout_fit_percent": self.heldout_fit_percent,
                "heldout_rmse_nm": self.heldout_rmse, "mean_heldout_fit_percent": self.mean_heldout_fit_percent,
                "closed_loop_fit_percent": self.closed_loop_fit_percent,
                "heldout_sim_rmse_rad": self.heldout_sim_rmse,
                "heldout_sim_window_gm_rmse_rad": self.heldout_sim_window_gm_rmse, "kept": self.kept,
                "note": self.note}


@on_single_blas_thread
def ladder_step(meas: Measurement, label: str, m: Model, *, closed_loop: bool = True, simulate: bool = True,
                sim_window_s: float = SIM_WINDOW_S) -> LadderStep:
    """Score one model on the held-out blocks (see :class:`LadderStep`)."""
    b = Bundle(m, meas, jacobians=any(e.has_hook("id_shift") for e in m.effects))
    _, test = b.split()
    r = b.base_residual()
    y = b.u_smooth  # the measured command, filtered like the residual; the same for every step
    met = metrics(y[test], (y - r)[test], b.ctx.joints)
    cl = None
    se, sim_note = None, ""
    if closed_loop and b.meas.q_ref is not None and b.meas.controller:
        try:
            rep = closed_loop_replay(m, b.meas, test)
            cl = {j: v["fit_percent"] for j, v in rep.per_joint.items()}
        except ValueError as exc:  # a model that cannot be simulated (a negative payload mass)
            sim_note = f"not simulated: {exc}"
    if simulate and not sim_note:
        try:
            se = simulation_error(m, b, test, sim_window_s)
        except ValueError as exc:  # a model that cannot be simulated (a negative payload mass)
            sim_note = f"not simulated: {exc}"
    sim = se.as_dict() if se is not None else None
    fitp = {j: v["fit_percent"] for j, v in met.items()}
    finite = [v for v in fitp.values() if np.isfinite(v)]
    blk = np.floor((b.t - b.t[0]) / BLOCK_S).astype(int)
    tau_blocks = np.array([np.mean(r[test & (blk == k)] ** 2, axis=0) for k in np.unique(blk[test])])
    return LadderStep(label=label, model=m, heldout_fit_percent=fitp,
                      heldout_rmse={j: v["rmse"] for j, v in met.items()}, closed_loop_fit_percent=cl,
                      mean_heldout_fit_percent=float(np.mean(finite)) if finite else float("nan"),
                      heldout_sim_rmse=sim["rmse"] if sim is not None else None,
                      heldout_sim_window_gm_rmse=sim["window_gm_rmse"] if sim is not None else None,
                      tau_blocks=tau_blocks,
                      sim_windows=se.per_window if se is not None else None, note=sim_note)


def ladder(meas: Measurement, models: Sequence[tuple[str, Model]], *, closed_loop: bool = True,
           simulate: bool = True) -> list[LadderStep]:
    """Held-out torque RMSE and fit %, simulated motion error and closed-loop replay fit % of each model."""
    return [ladder_step(meas, label, m, closed_loop=closed_loop, simulate=simulate) for label, m in models]


def step_verdict(prev: LadderStep, new: LadderStep, ref: LadderStep, floors: tuple[np.ndarray, np.ndarray]):
    """Does ``new`` improve on ``prev``? ``(ok, reasons, helped_joints)``.

    Both the held-out torque RMSE and the simulated motion error must fall pooled over the
    joints (each joint divided by ``ref``'s, the nominal step, so every joint counts alike; the
    simulated error is the geometric mean over the windows, ``heldout_sim_window_gm_rmse``, the
    measure ``diagnose``'s simulation check uses, so a step ``diagnose`` accepted for a few
    windows is judged on the same numbers),
    and no joint may rise beyond its noise floor (``floors``: torque [N m], position; plus the
    metric's own sampling noise, :func:`~huminitive_env.identify.validation.significant_rises`).
    """
    joints = list(prev.heldout_rmse)
    f_tau, f_q = floors
    reasons = []

    def vec(step, attr):
        d = getattr(step, attr)
        return np.array([d[j] if d[j] is not None else np.inf for j in joints], float)

    def pooled(step, attr):
        a, r = vec(step, attr), vec(ref, attr)
        ok = np.isfinite(r) & (r > 0)
        return float(np.mean((a[ok] / r[ok]) ** 2)) if ok.any() else float("nan"), a

    p0, a0 = pooled(prev, "heldout_rmse")
    p1, a1 = pooled(new, "heldout_rmse")
    if not p1 < p0:
        reasons.append(f"the pooled held-out torque error does not fall ({p0:.4g} -> {p1:.4g} of the nominal's)")
    up = significant_rises(prev.tau_blocks, new.tau_blocks, f_tau)
    if up:
        reasons.append("held-out torque RMSE rises beyond the noise floor on " +
                       ", ".join(f"{joints[i]} ({a0[i]:.4g} -> {a1[i]:.4g} N m)" for i in up))
    helped = {j for j, x0, x1 in zip(joints, a0, a1) if x1 < x0}
    if prev.heldout_sim_rmse is not None and new.heldout_sim_rmse is None:
        reasons.append(f"its model cannot be simulated, so the simulated motion error cannot confirm it ({new.note})")
    if prev.heldout_sim_rmse is not None and new.heldout_sim_rmse is not None:
        sim_attr = ("heldout_sim_window_gm_rmse" if all(s.heldout_sim_window_gm_rmse is not None
                                                        for s in (prev, new, ref)) else "heldout_sim_rmse")
        s0, b0 = pooled(prev, sim_attr)
        s1, b1 = pooled(new, sim_attr)
        if np.isfinite(s0) and not s1 < s0:
            reasons.append(f"the pooled simulated motion error does not fall ({s0:.4g} -> {s1:.4g} of the nominal's)")
        if prev.sim_windows is not None and new.sim_windows is not None and len(prev.sim_windows):
            upq = significant_rises(prev.sim_windows, new.sim_windows, f_q)
        else:
            upq = [i for i in range(len(joints)) if not np.isfinite(b1[i])]
        if upq:
            reasons.append("simulated motion error rises beyond the noise floor on " +
                           ", ".join(f"{joints[i]} ({b0[i]:.3g} -> {b1[i]:.3g})" for i in upq))
        helped -= {joints[i] for i in upq}
    return not reasons, reasons, [j for j in joints if j in helped]


@dataclass
class LoopResult:
    model: Model
    rounds: list[Diagnosis]
    added: list[str]
    ladder: list[LadderStep]
    fits: list[FitOutcome]
    dropped: list = field(default_factory=list)
    """Steps tried and not kept: ``{label, reasons}``."""

    def as_dict(self) -> dict:
        return {"added": self.added, "model": self.model.describe(),
                "rounds": [{"verdict": d.verdict, "message": d.message, "best": d.best.effect if d.best else None}
                           for d in self.rounds],
                "ladder": [s.as_dict() for s in self.ladder], "dropped": self.dropped}


@on_single_blas_thread
def identify_loop(meas: Measurement, model: Model, *, max_rounds: int = 3, candidates=None,
                  closed_loop: bool = True, extra_effects: Sequence[type[Effect]] = (),
                  first: Diagnosis | None = None, max_tries: int = 3, loss: str = "auto") -> LoopResult:
    """diagnose -> add the best accepted effect -> refit (all parameters) -> keep the step only if
    it lowers the held-out torque error and the simulated held-out motion error (pooled) with no
    joint rising beyond its noise floor (:func:`step_verdict`); otherwise refit the effect on the
    joints it helped, else drop it and try the next accepted candidate (at most ``max_tries`` per
    round). Until nothing is accepted and kept, or ``max_rounds``. ``first`` reuses an existing
    diagnosis of ``model``."""
    rounds, added, fits, dropped = [], [], [], []
    cur = model
    nominal = ladder_step(meas, "nominal", model, closed_loop=closed_loop)
    steps = [nominal]
    b0 = Bundle(model, meas, jacobians=False)
    _, test0 = b0.split()
    floors = noise_floors(b0, test0)
    for k in range(max_rounds):
        d = first if (k == 0 and first is not None) else diagnose(meas, cur, candidates=candidates,
                                                                   extra_effects=extra_effects, loss=loss)
        rounds.append(d)
        if d.verdict == "parameters_drift":
            dropped.append({"label": f"+{d.best.effect}", "reasons": ["its parameters drift over the log: " +
                                                                       "; ".join(d.drift["text"])]})
            break
        kept = False
        for c in [c for c in d.candidates if c.accepted][:max_tries]:
            label = f"+{c.effect}" if c.action == "add" else f"retuned {c.effect}"
            if c.action == "add":
                # a candidate diagnose fitted with a shared parameter (one lag time constant) is added as such
                what = c.fitted if c.fitted is not None and c.fitted.shared else c.effect
                out = fit(meas, cur, [what], refit_existing=True, loss=loss)
            else:
                eff = cur.get(c.effect)
                out = fit(meas, cur.with_effects([e for e in cur.effects if e is not eff]), [eff], loss=loss)
            step = ladder_step(meas, label, out.model, closed_loop=closed_loop)
            ok, reasons, helped = step_verdict(steps[-1], step, nominal, floors)
            if not ok and c.action == "add" and helped and any(p.per_joint for p in get_effect(c.effect).params):
                eff_j = [j for j in helped if j in cur.ctx.joints]
                if eff_j and len(eff_j) < len(cur.ctx.joints):
                    spec = f"{c.effect}@{'+'.join(eff_j)}"
                    out2 = fit(meas, cur, [spec], refit_existing=True, loss=loss)
                    step2 = ladder_step(meas, f"{label}@{'+'.join(eff_j)}", out2.model, closed_loop=closed_loop)
                    ok2, reasons2, _ = step_verdict(steps[-1], step2, nominal, floors)
                    if ok2:
                        out, step, ok = out2, step2, True
                        step.note = "refitted on the joints it helps: " + "; ".join(reasons)
                    else:
                        reasons = reasons + [f"refitted on {', '.join(eff_j)}: " + "; ".join(reasons2)]
            if ok:
                fits.append(out)
                cur = out.model
                steps.append(step)
                if c.action == "add":
                    added.append(c.effect)
                kept = True
                break
            dropped.append({"label": label, "reasons": reasons})
        if not kept:
            break
    return LoopResult(model=cur, rounds=rounds, added=added, ladder=steps, fits=fits, dropped=dropped)


def refine_rollout(meas: Measurement, model: Model, effects: Sequence[str] | None = None, *,
                   duration_s: float = 10.0, max_nfev: int = 10) -> FitOutcome:
    """Simulation-based refit: the named effects' parameters (default: all) minimise the
    closed-loop replay position error on the training blocks of the first ``duration_s``.

    For effects whose inverse-dynamics signature is incomplete (backlash impacts, the
    transmissions' damping) or to check an inverse-dynamics fit in the loop the robot ran.
    Each evaluation is one simulation, so this is the slow path: seconds per parameter and
    iteration (``least_squares`` with forward differences, ``max_nfev`` evaluations).
    """
    from scipy.optimize import least_squares

    t0 = time.perf_counter()
    if meas.q_ref is None or not meas.controller:
        raise ValueError("the rollout refit needs setpoints (q_ref) and the sidecar's controller")
    n = min(meas.n, int(round(duration_s / meas.dt)))
    m = meas.slice(0, n)
    b = Bundle(model, m, jacobians=False)
    train, _ = b.split()
    names = list(effects) if effects else model.effect_names()
    free = [e for e in model.effects if e.name in names]
    if not free:
        raise ValueError(f"none of {names} is in the model ({model.describe()})")
    sizes = [len(e.theta()) for e in free]
    x0 = np.concatenate([e.theta() for e in free])
    lo = np.concatenate([e.bounds()[0] for e in free])
    hi = np.concatenate([e.bounds()[1] for e in free])
    x0 = np.clip(x0, lo + 1e-9 * np.maximum(hi - lo, 1), hi - 1e-9 * np.maximum(hi - lo, 1))
    scale = np.maximum(np.std(m.q[train], axis=0), 1e-6)

    def model_of(x):
        vals, k, out = {}, 0, []
        for e, s in zip(free, sizes):
            out.append(e.with_values(e.unpack(x[k:k + s])))
            k += s
        it = iter(out)
        return model.with_effects([next(it) if any(e is f for f in free) else e for e in model.effects]), out

    def fun(x):
        mm, _ = model_of(x)
        rep = closed_loop_replay(mm, m, train)
        err = (rep.measured - rep.model)[train] / scale
        return np.nan_to_num(err, nan=10.0).ravel()

    res = least_squares(fun, x0, bounds=(lo, hi), method="trf", x_scale="jac", max_nfev=max_nfev,
                        diff_step=1e-3)
    new_model, fitted = model_of(res.x)
    J = res.jac
    s2 = 2 * res.cost / max(J.shape[0] - len(res.x), 1)
    from huminitive_env.identify.fitting import integrated_time

    r = res.fun.reshape(-1, len(model.ctx.joints))
    tau = integrated_time(r)
    std = np.sqrt(np.maximum(np.diag(np.linalg.pinv(J.T @ J)) * s2 * tau, 0.0))
    pnames = [f"{e.name}.{x}" for e in fitted for x in e.theta_names()]
    result = FitResult(effects=fitted, theta=res.x, names=pnames, std=std, residual=np.zeros((0, 0)),
                       cost=float(res.cost), nfev=int(res.nfev), success=bool(res.success), tau=tau)
    return FitOutcome(model=new_model, result=result, added=[], seconds=time.perf_counter() - t0)
