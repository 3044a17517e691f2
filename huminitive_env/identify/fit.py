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
from huminitive_env.identify.fitting import FitResult, fit_effects
from huminitive_env.identify.io import Measurement
from huminitive_env.identify.model import Model
from huminitive_env.identify.residual import Bundle

__all__ = ["FitOutcome", "fit", "ladder", "identify_loop", "LadderStep", "refine_rollout"]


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
        for e in self.result.effects:
            for p in e.params:
                vals = np.atleast_1d(e.values[p.name])
                js = e.joints if p.per_joint else ["all"]
                for j, v in zip(js, vals):
                    ci = ints[e.name][p.name][j] if p.per_joint else ints[e.name][p.name]
                    rows.append({"effect": e.name, "parameter": p.name, "joint": j, "value": float(v), "ci95": ci,
                                 "unit": p.unit})
        return rows


def _as_effect(x, ctx) -> Effect:
    if isinstance(x, Effect):
        return x.bind(ctx.joints)
    if isinstance(x, type) and issubclass(x, Effect):
        return x.on_model(ctx)
    name, _, js = str(x).partition("@")
    return get_effect(name).on_model(ctx, js.split("+") if js else None)


def fit(meas: Measurement, model: Model, add: Sequence = (), *, refit_existing: bool = False,
        bundle: Bundle | None = None, max_nfev: int = 80, relinearise: bool = True) -> FitOutcome:
    """Fit ``add`` (names like ``"coulomb"`` / ``"coulomb@elbow+wrist"`` or Effect instances/classes)
    on top of ``model``; returns the new model with fitted values."""
    t0 = time.perf_counter()
    new = [_as_effect(x, model.ctx) for x in add]
    b = bundle or Bundle(model, meas)
    train, _ = b.split()
    rows = b.fit_rows(train)
    base_r = b.base_residual()
    rms = np.sqrt(np.mean(base_r[train] ** 2, axis=0))
    w = 1.0 / np.maximum(rms, 1e-9 * max(float(rms.max()), 1e-12))
    free = (list(model.effects) if refit_existing else []) + new
    fixed = [] if refit_existing else list(model.effects)
    order = list(model.effects) + new
    res = fit_effects(b, free, fixed, rows, w, order=order, max_nfev=max_nfev)
    fitted = dict(zip([id(e) for e in free], res.effects))
    effects = [fitted.get(id(e), e) for e in order]
    out_model = model.with_effects(effects, name=model.name)
    shifty = any(e.has_hook("id_shift") and getattr(e, "shift_dynamic", True) for e in res.effects)
    if relinearise and shifty:
        b2 = Bundle(out_model, meas)
        free2 = [e for e in out_model.effects if any(e is f for f in res.effects)]
        fixed2 = [e for e in out_model.effects if not any(e is f for f in res.effects)]
        res = fit_effects(b2, free2, fixed2, b2.fit_rows(train), w, order=out_model.effects, max_nfev=max_nfev,
                          init="current")
        fitted = dict(zip([id(e) for e in free2], res.effects))
        out_model = out_model.with_effects([fitted.get(id(e), e) for e in out_model.effects], name=model.name)
        b = b2
    return FitOutcome(model=out_model, result=res, added=[e.name for e in new], seconds=time.perf_counter() - t0,
                      bundle=None)


@dataclass
class LadderStep:
    label: str
    model: Model
    heldout_fit_percent: dict
    heldout_rmse: dict
    closed_loop_fit_percent: dict | None = None
    mean_heldout_fit_percent: float = 0.0

    def as_dict(self) -> dict:
        return {"label": self.label, "model": self.model.describe(), "heldout_fit_percent": self.heldout_fit_percent,
                "heldout_rmse_nm": self.heldout_rmse, "mean_heldout_fit_percent": self.mean_heldout_fit_percent,
                "closed_loop_fit_percent": self.closed_loop_fit_percent}


def ladder(meas: Measurement, models: Sequence[tuple[str, Model]], *, closed_loop: bool = True) -> list[LadderStep]:
    """Held-out inverse-dynamics fit % (and closed-loop replay fit %) of each model in turn."""
    steps = []
    for label, m in models:
        b = Bundle(m, meas, jacobians=any(e.has_hook("id_shift") for e in m.effects))
        _, test = b.split()
        r = b.base_residual()
        u = b.u_raw
        for e in m.effects:
            if e.has_hook("id_actuator"):
                u = e.id_actuator(u, b, e.values)
        y = b.smooth(u)
        met = metrics(y[test], (y - r)[test], b.ctx.joints)
        cl = None
        if closed_loop and b.meas.q_ref is not None and b.meas.controller:
            rep = closed_loop_replay(m, b.meas, test)
            cl = {j: v["fit_percent"] for j, v in rep.per_joint.items()}
        fitp = {j: v["fit_percent"] for j, v in met.items()}
        steps.append(LadderStep(label=label, model=m, heldout_fit_percent=fitp,
                                heldout_rmse={j: v["rmse"] for j, v in met.items()}, closed_loop_fit_percent=cl,
                                mean_heldout_fit_percent=float(np.mean(list(fitp.values())))))
    return steps


@dataclass
class LoopResult:
    model: Model
    rounds: list[Diagnosis]
    added: list[str]
    ladder: list[LadderStep]
    fits: list[FitOutcome]

    def as_dict(self) -> dict:
        return {"added": self.added, "model": self.model.describe(),
                "rounds": [{"verdict": d.verdict, "message": d.message, "best": d.best.effect if d.best else None}
                           for d in self.rounds],
                "ladder": [s.as_dict() for s in self.ladder]}


def identify_loop(meas: Measurement, model: Model, *, max_rounds: int = 3, candidates=None,
                  closed_loop: bool = True, extra_effects: Sequence[type[Effect]] = (),
                  first: Diagnosis | None = None) -> LoopResult:
    """diagnose -> add the best accepted effect -> refit (all parameters), until nothing is
    accepted (or ``max_rounds``). ``first`` reuses an existing diagnosis of ``model``."""
    rounds, added, fits = [], [], []
    models = [("nominal", model)]
    cur = model
    for k in range(max_rounds):
        d = first if (k == 0 and first is not None) else diagnose(meas, cur, candidates=candidates,
                                                                   extra_effects=extra_effects)
        rounds.append(d)
        best = d.best
        if best is None:
            break
        if best.action == "add":
            out = fit(meas, cur, [best.effect], refit_existing=True)
            added.append(best.effect)
            label = f"+{best.effect}"
        else:
            # retune: refit that effect's parameters
            eff = cur.get(best.effect)
            out = fit(meas, cur.with_effects([e for e in cur.effects if e is not eff]), [eff])
            label = f"retuned {best.effect}"
        fits.append(out)
        cur = out.model
        models.append((label, cur))
    return LoopResult(model=cur, rounds=rounds, added=added, ladder=ladder(meas, models, closed_loop=closed_loop),
                      fits=fits)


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
