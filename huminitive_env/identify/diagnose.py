"""Which physical effect is the model missing? (the ``diagnose`` step)

For every library effect not yet in the model (*add* candidates) and every effect already in
it (*retune* candidates: its parameters refitted), :func:`diagnose` fits the parameters on
the training blocks of the inverse-dynamics residual (see
:mod:`huminitive_env.identify.residual`), then scores on the held-out blocks:

* ``heldout_error_reduction`` = ``1 - SSE_new / SSE_model`` of the held-out torque residual
  (pooled over joints after dividing each joint by its starting RMS, so every joint counts
  alike); ``per_joint_reduction`` the same per joint;
* ``delta_bic`` = ``n_eff sum_j ln(SSE_new,j / SSE_model,j) + k ln(n_eff n_joints)`` with
  ``n_eff = n_test / tau`` (``tau`` the residual's integrated autocorrelation time); negative
  favours the candidate. Candidates are ranked by ``delta_bic``, most negative first, except
  that a simpler effect moves ahead of one that contains it (Coulomb ahead of Stribeck or
  load-dependent friction) when its held-out remaining error is within 5 % (parsimony between
  nested effects).

A candidate is *accepted* when ``delta_bic < -10`` (strong evidence), it removes at least
``min_reduction`` (default 25 %) of the held-out error of one of its joints, some fitted
parameter's 95 % interval excludes its no-effect value (``Param.null``), and -- for actuator,
sensor, transmission and user effects, which change what the residual compares with -- it also
lowers the simulation-based held-out error (open-loop multiple shooting from the measured state,
:mod:`huminitive_env.identify.validation`); a friction law is rejected when that error clearly rises
with it (the stiction bound can absorb any small residual at rest). On measured torque (sidecar ``torque_source``) the
actuator effects are not candidates. The best accepted candidate is refitted on five consecutive
windows of the log; parameters that move beyond their intervals give the verdict
``parameters_drift`` (a time-varying effect no stationary library effect describes). Otherwise the
verdict is ``missing_effect`` (best accepted candidate adds an effect), ``parameter_off`` (best
accepted candidate retunes an existing effect: "parameter X of effect E is off") or ``none`` ("no
effect in the library explains the residual", then the residual's structure is described).
Joints reported for a candidate are those where it removes >= ``min_reduction`` / 2 of the
held-out error.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from huminitive_env.identify.effects import EFFECTS, Effect, get_effect, is_plugin_effect
from huminitive_env.identify.failure import describe_structure, failure_map, structure, whiteness
from huminitive_env.identify.fitting import SPIKE_FRACTION_OF_RMS, FitResult, bic_delta, fit_effects, integrated_time, \
    robust_loss, single_blas_thread
from huminitive_env.identify.grasp_rig import contact_phases
from huminitive_env.identify.io import Measurement
from huminitive_env.identify.model import Model
from huminitive_env.identify.residual import BLOCK_S, TRIM_S, Bundle, require_split
from huminitive_env.identify.validation import SIM_CHECKED_KINDS, SIM_REFUTED_KINDS, SIM_WINDOW_S, SimError, \
    direction_asymmetry, drift, noise_floors, null_in_interval, significant_rises, simulation_error, window_ratio

__all__ = ["Candidate", "Diagnosis", "diagnose", "DEFAULT_CANDIDATES", "ACCEPT_BIC", "MIN_REDUCTION"]

DEFAULT_CANDIDATES = ("coulomb", "load_friction", "viscous", "stribeck", "payload", "link_mass", "armature", "lag", "delay",
                      "saturation", "torque_bias", "torque_gain", "sensor_offset", "elasticity", "backlash",
                      "contact_friction", "pad_viscoelastic")
"""Library candidates; the grasp ones (contact_friction, pad_viscoelastic) apply only to models with finger
pads and are skipped on others."""
ACCEPT_BIC = -10.0
MIN_REDUCTION = 0.25
PARSIMONY_TOL = 0.05
SIM_MIN_GAIN = 0.98
"""The simulation check passes when the pooled held-out motion error (squared, each window and joint divided by the
starting model's, :func:`validation.window_ratio`) falls below 0.98 of the starting model's, and no joint rises by more
than its position noise floor."""
SIM_REFUTE_RATIO = 1.25
"""A friction law is refuted when the pooled ratio of simulated held-out mean squared errors with / without it exceeds
this (the starting model's error below 0.8 of the law's). Tuning seeds of the generalization benchmark: two catch-all
laws on clean data 2.3 and 249; true friction laws alone 0.0003-0.89; true Coulomb friction with a rotor inertia also
missing 1.16."""


@dataclass
class Candidate:
    effect: str
    action: str  # "add" | "retune"
    joints: list[str]
    params: dict
    intervals: dict
    heldout_error_reduction: float
    per_joint_reduction: dict
    delta_bic: float
    train_error_reduction: float
    n_params: int
    accepted: bool
    evidence: dict
    fitted: Effect | None = field(default=None, repr=False)
    nominal_params: dict | None = None
    off_parameters: list = field(default_factory=list)
    seconds: float = 0.0
    unidentifiable: list = field(default_factory=list)
    kind: str = "user"
    rejected_because: list = field(default_factory=list)
    """Why a candidate that passed the torque score was not accepted (checks of :mod:`validation`)."""
    null_in_interval: list = field(default_factory=list)
    outliers: dict | None = None
    """With a robust loss: the fit rows it down-weighted."""
    per_run_reduction: dict = field(default_factory=dict)
    """With several runs: the held-out error reduction on each held-out whole run (must be positive on each)."""
    sim_check: dict | None = None
    """Simulation-based held-out error without / with the candidate (actuator, sensor, transmission, user effects:
    ``gate`` "improve"; friction laws: "refute"; a rotor inertia inside an accepted transmission: "reference", not a
    gate)."""
    equivalent: list = field(default_factory=list)
    """Accepted candidates that predict the held-out torque the same (this data cannot tell them apart)."""
    delta_bic_data: float | None = None
    """The delta BIC's data term, without the ``k ln n`` parameter charge: the evidence the held-out torque gives."""
    residual: np.ndarray | None = field(default=None, repr=False)
    cross_validated: dict | None = None
    """Set when the held-out blocks could not test the candidate (its fitted torque is silent there,
    :func:`_heldout_activity`) and it was scored by 3-fold cross-validation instead: ``{"heldout_activity_ratio",
    "folds"}``."""
    cv_folds: list = field(default_factory=list, repr=False)
    """With :attr:`cross_validated`: ``(held-out mask, effect fitted without those samples)`` per fold."""

    def as_dict(self) -> dict:
        d = {"effect": self.effect, "action": self.action, "kind": self.kind, "joints": self.joints,
             "params": self.params,
             "intervals": self.intervals, "heldout_error_reduction": self.heldout_error_reduction,
             "per_joint_reduction": self.per_joint_reduction, "delta_bic": self.delta_bic,
             "train_error_reduction": self.train_error_reduction, "n_params": self.n_params,
             "accepted": self.accepted, "evidence": self.evidence, "seconds": self.seconds,
             "unidentifiable": self.unidentifiable, "rejected_because": self.rejected_because,
             "null_in_interval": self.null_in_interval, "sim_check": self.sim_check,
             "per_run_reduction": self.per_run_reduction, "equivalent": self.equivalent,
             "delta_bic_data": self.delta_bic_data, "cross_validated": self.cross_validated}
        if self.action == "retune":
            d["nominal_params"] = self.nominal_params
            d["off_parameters"] = self.off_parameters
        return d


@dataclass
class Diagnosis:
    candidates: list[Candidate]
    verdict: str
    message: str
    model: Model
    base_rms: dict
    failure: dict
    whiteness: dict
    structure: dict
    structure_text: list[str]
    seconds: float
    bundle: Bundle | None = field(default=None, repr=False)
    skipped: dict = field(default_factory=dict)
    """Library candidates not tried, with the reason (e.g. actuator effects on measured torque)."""
    drift: dict | None = None
    """The best accepted candidate refitted on consecutive windows (:func:`validation.drift`)."""
    runs: dict | None = None
    """With several runs: ``{"names", "samples", "heldout"}`` (whole runs are held out)."""
    warnings: list = field(default_factory=list)
    """E.g. a held-out part too small to judge."""
    robust: dict | None = None
    """The robust loss used (heavy-tailed residual) and the rows it down-weighted, else None."""
    asymmetry: list = field(default_factory=list)
    """When the best candidate is a friction effect: joints whose friction differs by direction
    (:func:`validation.direction_asymmetry`)."""

    @property
    def missing_effect_found(self) -> bool:
        return self.verdict == "missing_effect"

    @property
    def best(self) -> Candidate | None:
        acc = [c for c in self.candidates if c.accepted]
        return acc[0] if acc else None

    def as_dict(self) -> dict:
        best = self.best
        return {
            "missing_effect_found": self.missing_effect_found,
            "verdict": self.verdict,
            "message": self.message,
            "best": best.effect if best else None,
            "candidates": [c.as_dict() for c in self.candidates],
            "model": self.model.describe(),
            "base_rms_nm": self.base_rms,
            "failure_map": self.failure,
            "whiteness": self.whiteness,
            "structure": self.structure,
            "structure_text": self.structure_text,
            "seconds": self.seconds,
            "skipped": self.skipped,
            "drift": self.drift,
            "runs": self.runs,
            "warnings": self.warnings,
            "asymmetry": self.asymmetry,
            "robust": self.robust,
            "method": {"residual": (f"inverse dynamics ({self.bundle.differentiator} differentiator, {self.bundle.cutoff_hz:g} Hz, "
                                    "consistent filtering)") if self.bundle is not None else "inverse dynamics",
                       "optimizer": "scipy.optimize.least_squares (trf)",
                       "split": ("1 s blocks, every third held out" if not self.runs
                                 else "whole runs: every third run held out (the last of two)"),
                       "accept": (f"delta_bic < {ACCEPT_BIC} and >= {MIN_REDUCTION:.0%} held-out reduction on a joint; "
                                  "an interval excluding the no-effect value; actuator, sensor, transmission and "
                                  "user effects must also lower the simulated held-out joint motion error, friction "
                                  "laws must not clearly raise it")},
        }


def _param_dict(e: Effect) -> dict:
    return e.to_dict()["params"]


def _joint_weights(r: np.ndarray, mask: np.ndarray) -> np.ndarray:
    rms = np.sqrt(np.mean(r[mask] ** 2, axis=0))
    return 1.0 / np.maximum(rms, 1e-9 * max(float(rms.max()), 1e-12))


def _score(b: Bundle, base_r, new_r, train, test, w, k, joints, effect_joints, min_reduction):
    sse_b = np.sum((base_r[test] * w) ** 2, axis=0)
    sse_n = np.sum((new_r[test] * w) ** 2, axis=0)
    red_pooled = 1.0 - float(sse_n.sum() / max(sse_b.sum(), 1e-300))
    per = 1.0 - sse_n / np.maximum(sse_b, 1e-300)
    tr_b = np.sum((base_r[train] * w) ** 2)
    tr_n = np.sum((new_r[train] * w) ** 2)
    tau = integrated_time(new_r[test])
    dbic = bic_delta(sse_n, sse_b, int(test.sum()), k, tau)
    dbic_data = bic_delta(sse_n, sse_b, int(test.sum()), 0, tau)
    # (an effect on one joint can change every joint's residual: report all joints it helps)
    sig_joints = [j for j, x in zip(joints, per) if x >= min_reduction / 2]
    return red_pooled, {j: float(x) for j, x in zip(joints, per)}, dbic, 1 - tr_n / max(tr_b, 1e-300), sig_joints, \
        float(per.max()), dbic_data


def _evidence(e: Effect, b: Bundle, base_r, new_r, test, joints) -> dict:
    delta = (base_r - new_r)[test]
    br = base_r[test]
    corr = {}
    for i, j in enumerate(joints):
        sd = float(np.std(delta[:, i])) * float(np.std(br[:, i]))
        corr[j] = float(np.mean((delta[:, i] - delta[:, i].mean()) * (br[:, i] - br[:, i].mean())) / sd) if sd > 0 \
            else 0.0
    # where the removed error was (largest region by removed share)
    removed = br ** 2 - new_r[test] ** 2
    fm = failure_map(np.sqrt(np.maximum(removed, 0)), b.q[test], b.qd[test], b.qdd[test], b.u_smooth[test],
                     b.t[test], joints, quantity="removed error", top=2, units=b.ctx.position_units,
                     extra_regions=[(lab, m[test]) for lab, m in contact_phases(b)])
    where = {j: fm[j]["summary"] for j in joints if abs(corr[j]) > 0.3}
    return {"signature": type(e).signature, "correlation_with_residual": corr, "where_removed": where}


def diagnose(meas: Measurement, model: Model | None = None, *, candidates: Sequence[str] | None = None,
             extra_effects: Sequence[type[Effect]] = (), retune: bool = True, min_reduction: float = MIN_REDUCTION,
             bundle: Bundle | None = None, max_nfev: int = 40, sim_check: float | None = SIM_WINDOW_S,
             drift_check: bool = True, loss: str = "auto") -> Diagnosis:
    """Rank candidate effects by the held-out error they remove (see the module docstring).

    ``loss``: ``"auto"`` fits with a robust soft-L1 loss when the residual is heavy-tailed (torque spikes), see
    :func:`~huminitive_env.identify.fitting.robust_loss`; ``"soft_l1"``, ``"huber"`` always, ``"linear"`` never.

    ``sim_check``: window length [s] of the simulation-based check of actuator, sensor,
    transmission, user and friction effects (``None`` switches it off); ``drift_check``: refit the best
    accepted candidate on five consecutive windows and report parameters that drift.
    """
    with single_blas_thread():
        return _diagnose(meas, model, candidates=candidates, extra_effects=extra_effects, retune=retune,
                         min_reduction=min_reduction, bundle=bundle, max_nfev=max_nfev, sim_check=sim_check,
                         drift_check=drift_check, loss=loss)


def _diagnose(meas, model, *, candidates, extra_effects, retune, min_reduction, bundle, max_nfev, sim_check,
              drift_check, loss) -> Diagnosis:
    start = time.perf_counter()
    model = model or Model(joints=meas.joints)
    b = bundle or Bundle(model, meas)
    joints = list(b.ctx.joints)
    train, test = b.split()
    require_split(b, *b.split())
    base_r = b.base_residual()
    w = _joint_weights(base_r, train)
    fit_rows = b.fit_rows(train)
    robust = robust_loss(base_r[fit_rows] * w, (b.u_raw - b.u_smooth)[fit_rows], loss, noise_band=b.noise_band,
                         weights=w, torque_rms=b.torque_rms)
    warnings = heldout_warnings(b, test)
    present = set(model.effect_names())
    names = list(candidates) if candidates is not None else default_candidates()
    for cls in extra_effects:
        if cls.name not in names:
            names.append(cls.name)
    skipped: dict[str, str] = {}
    source = getattr(meas, "torque_source", "command")
    if source == "measured":
        for n in list(names):
            if n in EFFECTS and _needs_command(get_effect(n)):
                names.remove(n)
                skipped[n] = ("the torque column is measured joint torque (sidecar torque_source), not the command: "
                              "an effect between command and joint cannot be seen in it")
    results: list[Candidate] = []
    for name in names:
        if name in present:
            continue
        t0 = time.perf_counter()
        cls = get_effect(name)
        eff = cls.on_model(b.ctx)
        try:
            fit = fit_effects(b, [eff], model.effects, fit_rows, w, order=list(model.effects) + [eff],
                              max_nfev=max_nfev, robust=robust)
        except ValueError:  # an effect that does not apply to this model (e.g. a grasp effect on an arm)
            continue
        cand = _candidate(fit, "add", b, base_r, train, test, w, joints, min_reduction, t0)
        cand_fit = fit
        # Joint selection: where the effect fitted on a joint makes that joint's held-out error worse
        # (it fits training-block artifacts there), refit it on the joints it helps and keep the
        # better of the two by held-out reduction.
        helps = _joints_it_helps(cand, eff)
        if helps:
            sub = cls.on_model(b.ctx, helps)
            fit2 = fit_effects(b, [sub], model.effects, fit_rows, w, order=list(model.effects) + [sub],
                               max_nfev=max_nfev, robust=robust)
            cand2 = _candidate(fit2, "add", b, base_r, train, test, w, joints, min_reduction, t0)
            if cand2.heldout_error_reduction > cand.heldout_error_reduction:
                cand, cand_fit = cand2, fit2
        # Shareable parameters (a lag's time constant: drives alike): one value on all the effect's joints, kept
        # when the evidence prefers it (its fewer parameters make it comparable with a shared delay)
        if cls.shareable and cand.fitted is not None and len(cand.fitted.joints) > 1:
            shared = cand.fitted.sharing()
            fit3 = fit_effects(b, [shared], model.effects, fit_rows, w, order=list(model.effects) + [shared],
                               max_nfev=max_nfev, robust=robust, init="current")
            cand3 = _candidate(fit3, "add", b, base_r, train, test, w, joints, min_reduction, t0)
            if cand3.delta_bic < cand.delta_bic:
                cand, cand_fit = cand3, fit3
        activity = _heldout_activity(cand, base_r, train, test, w)
        if not b.heldout_runs() and cand.train_error_reduction >= min_reduction and activity < SILENT_FRACTION:
            cand = _cross_validated(cand, cand_fit, activity, b, model, base_r, train, test, w, joints, min_reduction,
                                    max_nfev, robust, t0)
        results.append(cand)
    if retune:
        for e in model.effects:
            if not e.params:
                continue
            t0 = time.perf_counter()
            fit = fit_effects(b, [e], [x for x in model.effects if x is not e], fit_rows, w, order=model.effects,
                              max_nfev=max_nfev, init="current", robust=robust)
            c = _candidate(fit, "retune", b, base_r, train, test, w, joints, min_reduction, t0)
            c.nominal_params = _param_dict(e)
            c.off_parameters = _off_parameters(e, fit)
            if not c.off_parameters:
                c.accepted = False
            results.append(c)
    results = _rank(results)
    sim_base = _simulation_checks(results, model, b, test, sim_check) if sim_check else None
    results = _order_equivalents(_arbitrate_neighbours(_rank(results)), base_r, test, w)
    acc = [c for c in results if c.accepted]
    drift_rep = None
    asym = []
    if acc and acc[0].action == "add" and acc[0].kind == "friction" and acc[0].fitted is not None:
        # the fit's residual (model + fitted effect); a friction law with no dry-friction level of its own (load-
        # dependent friction's mu r) is asked through the accepted Coulomb / Stribeck fit it contains
        c = next((x for x in acc if x.action == "add" and x.fitted is not None and x.kind == "friction"
                  and ({"torque_nm", "peak_nm"} & set(x.fitted.values))), None)
        if c is not None:
            asym = direction_asymmetry(b, c.residual, c.fitted, test)
    if acc and drift_check:
        c = acc[0]
        fixed = [e for e in model.effects if not (c.action == "retune" and e.name == c.effect)]
        rep = drift(b, c.fitted, fixed, train, w, joints=c.joints or None, robust=robust)
        drift_rep = rep.as_dict()
        drift_rep["effect"] = c.effect
    # structure of the starting model's residual
    fmap = failure_map(base_r[b.valid], b.q[b.valid], b.qd[b.valid], b.qdd[b.valid], b.u_smooth[b.valid],
                       b.t[b.valid], joints, units=b.ctx.position_units,
                       extra_regions=[(lab, m[b.valid]) for lab, m in contact_phases(b)])
    wh = whiteness(base_r[b.valid], step=b.decorrelation)
    st = structure(base_r, b.q, b.qd, b.qdd, b.u_smooth, b.t, joints, train, test)
    st_text = describe_structure(st, fmap)
    if acc and drift_rep and drift_rep["drifting"]:
        c = acc[0]
        verdict = "parameters_drift"
        msg = (f"no stationary effect in the library explains the residual: {c.effect} would remove "
               f"{100 * c.heldout_error_reduction:.0f} % of the held-out torque error, but its parameters drift over "
               f"the log: " + "; ".join(drift_rep["text"]) + " (a time-varying effect: warm-up, wear, temperature)")
    elif acc and acc[0].action == "add":
        c = acc[0]
        verdict = "missing_effect"
        msg = (f"missing effect: {c.effect} on joint(s) {', '.join(c.joints) or 'all'} removes "
               f"{100 * c.heldout_error_reduction:.0f} % of the held-out torque error (delta BIC {c.delta_bic:.0f})")
        if asym:
            msg += "; " + "; ".join(a["text"] for a in asym)
        if c.equivalent:
            msg += (f"; this data cannot tell it from {', '.join(c.equivalent)} (the same held-out torque within "
                    f"{100 * EQUIVALENT_TOL:.0f} % of the error left): the one with the fewest parameters is named")
    elif acc:
        c = acc[0]
        verdict = "parameter_off"
        offs = "; ".join(f"{o['parameter']} of {c.effect} on {o['joint']}: {o['nominal']:.4g} -> {o['fitted']:.4g} "
                         f"+- {o['ci95']:.2g} {o['unit']}" for o in c.off_parameters)
        msg = (f"no effect is missing, but parameters of the existing effect {c.effect} are off: {offs} "
               f"(removes {100 * c.heldout_error_reduction:.0f} % of the held-out error)")
    else:
        verdict = "none"
        white = all(jw["white"] for jw in wh["joints"])
        if st_text:
            msg = "no effect in the library explains the residual. " + " ".join(st_text)
        elif white:
            msg = "no effect in the library explains the residual; it looks like noise (the model fits)"
        else:
            msg = ("no effect in the library explains the residual; it is not white (correlated in time), but no "
                   "feature family describes it either")
    base_rms = {j: float(x) for j, x in zip(joints, np.sqrt(np.mean(base_r[b.valid] ** 2, axis=0)))}
    return Diagnosis(candidates=results, verdict=verdict, message=msg, model=model, base_rms=base_rms, failure=fmap,
                     whiteness=wh, structure=st, structure_text=st_text, seconds=time.perf_counter() - start,
                     bundle=b, skipped=skipped, drift=drift_rep, runs=_runs_info(b), warnings=warnings, asymmetry=asym,
                     robust=_robust_info(robust, acc[0] if acc else None))


def _robust_info(robust: dict | None, best: "Candidate | None") -> dict | None:
    if robust is None:
        return None
    out = dict(robust)
    out["why"] = (f"the logged torque has spikes (its content above the filter cutoff: excess kurtosis up to "
                  f"{max(robust['kurtosis']):.3g}, reaching {SPIKE_FRACTION_OF_RMS:g} x the torque's RMS"
                  f"): fits use scipy's {robust['loss']} loss with f_scale "
                  f"{robust['f_scale']:.3g} (weighted units)" if "kurtosis" in robust else "")
    if best is not None and best.outliers is not None:
        out["outliers_of_best"] = best.outliers
    return out


MIN_HELDOUT_BLOCKS = 3
"""Fewer held-out 1 s blocks than this (a log shorter than 9 s plus the 0.3 s edges) and the held-out score is
noisy: diagnose says so."""


def heldout_warnings(b: Bundle, test: np.ndarray) -> list[str]:
    """Warnings when the held-out part is too small to judge a candidate."""
    out = []
    if len(b.runs) > 1:
        held = b.heldout_runs()
        if len(held) < 2:
            out.append(f"only {len(held)} whole run of {len(b.runs)} is held out: an effect is judged on one run; "
                       f"give at least 6 runs for two held-out runs")
        return out
    n_blocks = len(b.blocks(test))
    if n_blocks < MIN_HELDOUT_BLOCKS:
        need = MIN_HELDOUT_BLOCKS * 3 * BLOCK_S + 2 * TRIM_S
        out.append(f"only {n_blocks} held-out {BLOCK_S:g} s block(s) ({b.meas.duration_s:.3g} s of data): the held-out "
                   f"score is too noisy to judge; log at least {need:.3g} s (or several runs)")
    return out


def _runs_info(b: Bundle) -> dict | None:
    if len(b.runs) < 2:
        return None
    names = list(b.meas.run_names or [f"run {k}" for k in range(len(b.runs))])
    return {"names": names, "samples": [int(e - a) for a, e in b.runs],
            "heldout": [names[k] for k in b.heldout_runs()]}


def _needs_command(cls) -> bool:
    nc = getattr(cls, "needs_command", None)
    return cls.kind == "actuator" if nc is None else bool(nc)


def default_candidates() -> list[str]:
    """The library candidates, then every effect loaded from a plugin file (``--plugin``)."""
    names = [n for n in DEFAULT_CANDIDATES if n in EFFECTS]
    names += [n for n, cls in EFFECTS.items() if n not in names and is_plugin_effect(cls)]
    return names


def _simulation_checks(results: list[Candidate], model: Model, b: Bundle, test: np.ndarray, window_s: float):
    """Accepted actuator, sensor, transmission and user effects must also lower the simulation-based held-out
    error (open-loop multiple shooting on the held-out blocks, joint positions): it cannot be gamed by changing the
    reference signal. No joint may rise significantly (:func:`validation.significant_rises`: beyond 2 % plus its
    position noise floor and 2 standard errors of the paired per-window change); the pooled error (each joint divided
    by the starting model's) must fall by at least 2 %. Accepted friction laws (:data:`validation.SIM_REFUTED_KINDS`)
    are rejected when the pooled error clearly rises with them (above :data:`SIM_REFUTE_RATIO`); one that cannot be
    simulated is kept (the torque evidence stands). The rotor inertia an accepted transmission contains is simulated
    for reference (:func:`_simulates_no_worse`)."""
    todo = [c for c in results if c.accepted and c.kind in SIM_CHECKED_KINDS + SIM_REFUTED_KINDS
            and c.fitted is not None]
    if not todo:
        return None
    gated = [c for c in todo if c.kind in SIM_CHECKED_KINDS]
    try:
        base = simulation_error(model, b, test, window_s)
    except ValueError as exc:  # the starting model cannot be simulated (e.g. a negative payload mass)
        for c in gated:
            c.accepted = False
            c.rejected_because.append(f"the simulation-based check cannot run: the starting model cannot be "
                                      f"simulated ({exc})")
        return None
    _, floor_q = noise_floors(b, test)
    fold_base: dict[bytes, SimError] = {}

    def errors(c: Candidate) -> tuple[SimError, SimError]:
        """(starting model, candidate) on the held-out windows: a cross-validated candidate's folds pooled, each fold's
        windows simulated with the fit made without them."""
        if not c.cv_folds:
            return base, simulation_error(_candidate_model(model, c), b, test, window_s)
        pairs = []
        for mask, fitted in c.cv_folds:
            key = np.packbits(mask).tobytes()
            if key not in fold_base:
                fold_base[key] = simulation_error(model, b, mask, window_s)
            pairs.append((fold_base[key], simulation_error(_candidate_model(model, c, fitted), b, mask, window_s)))
        return _pooled_windows([p[0] for p in pairs]), _pooled_windows([p[1] for p in pairs])

    def record(c: Candidate, gate: str) -> dict | None:
        try:
            base_c, new = errors(c)
        except ValueError as exc:
            if gate == "improve":
                c.accepted = False
                c.rejected_because.append(f"its model cannot be simulated: {exc}")
            return None
        ratio = window_ratio(base_c, new)
        rises = ([b.ctx.joints[i] for i in significant_rises(base_c.per_window, new.per_window, floor_q)]
                 if new.per_window is not None and base_c.per_window is not None else list(b.ctx.joints))
        c.sim_check = {"window_s": window_s, "windows": new.windows, "without": base_c.as_dict()["rmse"],
                       "with": new.as_dict()["rmse"], "pooled_ratio": ratio if np.isfinite(ratio) else None,
                       "joints_rising": rises, "improved": bool(ratio < SIM_MIN_GAIN and not rises), "gate": gate}
        return c.sim_check

    for c in todo:
        refute = c.kind in SIM_REFUTED_KINDS
        rec = record(c, "refute" if refute else "improve")
        if rec is None:
            continue
        ratio = rec["pooled_ratio"]
        if refute:
            rec["refuted"] = ratio is None or ratio > SIM_REFUTE_RATIO
            if rec["refuted"]:
                c.accepted = False
                c.rejected_because.append(
                    "its simulation diverges" if ratio is None else
                    f"the simulated held-out joint motion is clearly worse with it (pooled ratio of mean squared "
                    f"errors {ratio:.3g}, above {SIM_REFUTE_RATIO:g}): the torque it explains is not friction the "
                    "joints move with")
        elif not rec["improved"]:
            c.accepted = False
            why = (f"the simulated held-out joint motion does not improve (pooled error ratio "
                   f"{ratio:.3g}" if ratio is not None else "its simulation diverges")
            if rec["joints_rising"]:
                why += f"; worse on {', '.join(rec['joints_rising'])}"
            c.rejected_because.append(why + ("" if ratio is None else ")"))
    # the rotor inertia an accepted transmission contains is simulated too, for reference only (it is not an actuator
    # effect and is not gated): the transmission must not simulate the motion worse than it (_general_wins)
    simpler = {_nesting(c)[0] for c in todo if c.accepted and c.kind == "transmission" and _nesting(c)}
    for c in results:
        if c.accepted and c.sim_check is None and c.effect in simpler and c.fitted is not None:
            record(c, "reference")
    return base


def _candidate_model(model: Model, c: Candidate, fitted: Effect | None = None) -> Model:
    """The starting model with the candidate's fitted effect (or ``fitted``) added (or, for a retune, in place of the
    old one)."""
    fitted = c.fitted if fitted is None else fitted
    if c.action == "add":
        return model.with_effects(list(model.effects) + [fitted])
    return model.with_effects([fitted if e.name == c.effect else e for e in model.effects])


def _pooled_windows(errs: Sequence[SimError]) -> SimError:
    """One :class:`SimError` of the windows of several held-out sets (folds) together."""
    used = [e for e in errs if e.windows]
    if not used:
        return errs[0]
    if any(e.diverged or e.per_window is None for e in used):
        return SimError(rmse=np.full(len(used[0].joints), np.inf), windows=sum(e.windows for e in used),
                        joints=used[0].joints, diverged=True)
    pw = np.concatenate([np.asarray(e.per_window, float) for e in used])
    return SimError(rmse=np.sqrt(np.median(pw, axis=0)), windows=len(pw), joints=used[0].joints, per_window=pw)


def _rank(results: list[Candidate], tol: float = PARSIMONY_TOL) -> list[Candidate]:
    """Sort by delta BIC; then a simpler candidate moves ahead of a better-scored one that contains it
    (:data:`NESTED`: Stribeck and load-dependent friction contain Coulomb, elasticity and backlash a rotor
    inertia) unless the general one wins on every count (:func:`_general_wins`: more than ``tol`` less held-out
    error joint by joint, a decisive delta BIC, a simulated motion no worse): a general effect must not win on data
    the simpler one explains. The rule acts among accepted candidates. Effects that are neighbours but
    not nested (a lag and a delay, a payload and a link mass) are ranked by delta BIC alone, whose
    ``k ln n`` term already charges their parameters."""
    out = sorted(results, key=lambda c: c.delta_bic)
    slots = [i for i, c in enumerate(out) if c.accepted]  # the rule acts among accepted candidates: a rejected one
    acc = [out[i] for i in slots]                           # ranked between them must not shield a general one
    changed = True
    while changed:
        changed = False
        for i in range(len(acc) - 1):
            a, b = acc[i], acc[i + 1]
            if _nests(a, b) and not _general_wins(a, b, tol):
                acc[i], acc[i + 1] = b, a
                changed = True
    for i, c in zip(slots, acc):
        out[i] = c
    return out


NESTED = {"stribeck": ("coulomb", "decay_s_per_rad", 0.0), "load_friction": ("coulomb", None, None),
          "elasticity": ("armature", "compliance_rad_per_nm", 0.0), "backlash": ("armature", "half_gap_rad", 0.0)}
"""Effects that contain a simpler library effect as a special case: ``general -> (simpler, parameter, value)``, the
general effect being the simpler one when ``parameter`` takes ``value``. Stribeck with no decay is Coulomb,
load-dependent friction under a constant load is Coulomb, a rotor behind a stiff spring or a closed gap is armature.
A user effect declares its own with a class attribute ``generalizes = ("coulomb", "my_param", 0.0)``."""


NEIGHBOURS = ({"elasticity", "backlash"},)
"""Effects with nearly the same inverse-dynamics signature that neither contains: a compliant transmission and one
with a gap both put the link behind its motor-side encoder by a load-dependent angle. When both are accepted and the
second removes at least as much held-out error or scores within :data:`NEIGHBOUR_BIC_TOL` of the first, the
simulation-based held-out error (open-loop windows, which see the gap's free play) decides."""
NEIGHBOUR_BIC_TOL = 0.1
SIM_BLIND = ({"lag", "delay"},)
"""Pairs the simulated held-out motion cannot arbitrate, so it neither ranks them nor makes them distinct: a
first-order lag and a delay agree at low frequency (a lag T looks like a delay T). On 52 lag or delay cases of the
generalization benchmark's tuning seeds 10-15 where both were accepted, the open-loop windows (started from
filtered, quantised states) preferred the lag 47 times whatever the truth, and were right 26 times; even the true
delay simulated worse than a lag (a 5 ms delay at 200 Hz: 0.445 of the starting model's error with the true value,
0.345 with a 5 ms lag). They are ranked by delta BIC, and named as equivalent when their torque is."""


def _arbitrate_neighbours(results: list[Candidate]) -> list[Candidate]:
    acc = [c for c in results if c.accepted]
    if len(acc) < 2:
        return results
    top = acc[0]
    for group in NEIGHBOURS:
        if top.effect not in group:
            continue
        for other in acc[1:]:
            if other.effect not in group or other.action != top.action:
                continue
            close = (other.heldout_error_reduction >= top.heldout_error_reduction or
                     other.delta_bic <= top.delta_bic * (1 - NEIGHBOUR_BIC_TOL))
            r_top, r_oth = _sim_ratio(top), _sim_ratio(other)
            # only a clear difference in the simulated motion overrides the torque evidence: the open-loop windows
            # start from filtered, quantised states, and their error moves by tens of per cent with the start noise
            if close and r_top is not None and r_oth is not None and r_oth < SIM_DISTINCT_RATIO * r_top:
                i, k = results.index(top), results.index(other)
                results[i], results[k] = other, top
                other.evidence = dict(other.evidence, neighbour=(
                    f"ranked ahead of its neighbour {top.effect} (delta BIC {top.delta_bic:.0f} vs {other.delta_bic:.0f})"
                    f": its simulated held-out motion error is lower ({r_oth:.3g} vs {r_top:.3g} of the starting "
                    "model's)"))
            break
    return results


EQUIVALENT_TOL = 0.3
"""Two accepted candidates are observationally equivalent on this data when their held-out torque predictions differ
by less than 30 % of the error either leaves (weighted norms; what is left is mostly noise): e.g. a payload, a mass
error of the last link and a torque gain on a single pendulum all scale its gravity and inertia torque. Not
equivalent when the simulated held-out motion tells them apart (:data:`SIM_DISTINCT_RATIO`) or, for effects that do
not contain one another, when the data terms of their delta BIC (:attr:`Candidate.delta_bic_data`, without the
parameter charge) differ by :data:`DECISIVE_BIC` or more (the data prefer one strongly, however small the difference
looks). The parameter charge then names the simpler of equivalent candidates; it does not make them distinct."""
DECISIVE_BIC = 10.0
"""A delta-BIC difference this large is strong evidence (Kass and Raftery, 1995): the same threshold as acceptance."""


def _order_equivalents(results: list[Candidate], base_r, test, w) -> list[Candidate]:
    """Mark the accepted candidates equivalent to the best one; among them the one with the fewest parameters on
    the joints they act on comes first (then the library's order). The diagnosis names them all."""
    acc = [c for c in results if c.accepted and c.residual is not None]
    if len(acc) < 2:
        return results
    top = acc[0]
    names = list(top.per_joint_reduction)

    def same(c) -> bool:  # on the joints the two act on: joints neither touches would dilute the difference
        if _sim_distinct(c, top):
            return False
        # not nested (a lag and a delay, a gain and a mass): a decisive difference in what the data say (the delta
        # BIC's data term: the parameter charge separates a 4-parameter payload from a 1-parameter mass error that
        # fits the same) tells them apart; a general effect and the simpler one it contains stay equivalent (the
        # general one's extra freedom fits what else is there)
        if not (_nests(c, top) or _nests(top, c)) and abs(_data_term(c) - _data_term(top)) >= DECISIVE_BIC:
            return False
        # nested: the general one leaves clearly less on the joints it acts on (the ranking's own rule, _rank)
        for gen, simple in ((c, top), (top, c)):
            if _nests(gen, simple) and gen.effect != simple.effect and _general_wins(gen, simple):
                return False
        cols = [names.index(j) for j in set(c.joints) | set(top.joints)] or list(range(len(names)))
        left = min(float(np.linalg.norm(x.residual[test][:, cols] * w[cols])) for x in (c, top))
        return float(np.linalg.norm((c.residual - top.residual)[test][:, cols] * w[cols])) < EQUIVALENT_TOL * left

    eq = [c for c in acc[1:] if c.action == top.action and same(c)]
    if not eq:
        return results
    group = [top] + eq
    js = set().union(*[set(c.joints) for c in group])
    order = {n: i for i, n in enumerate(DEFAULT_CANDIDATES)}
    # a top the simulation ranked ahead of its neighbour keeps its place; else the fewest parameters, then a simpler
    # effect before one that contains it (Coulomb before load-dependent friction), then the evidence (delta BIC),
    # then the library's order
    def general(c) -> bool:
        return any(_nests(c, o) for o in group if o is not c and o.effect != c.effect)

    best = top if "neighbour" in top.evidence else \
        min(group, key=lambda c: (_n_on_joints(c, js), general(c), c.delta_bic, order.get(c.effect, len(order))))
    for c in group:
        c.equivalent = [o.effect for o in group if o is not c]
    if best is not top:
        i, k = results.index(top), results.index(best)
        results[i], results[k] = best, top
    return results


def _data_term(c: Candidate) -> float:
    return c.delta_bic if c.delta_bic_data is None else c.delta_bic_data


def _sim_ratio(c: Candidate, gated_only: bool = False) -> float | None:
    """The candidate's simulated held-out error ratio (:func:`validation.window_ratio`), or None. ``gated_only``: only
    that of an effect the simulation must see improve (a friction law's ratio scatters by tens of per cent between
    laws that leave the same torque, and a reference simulation gates nothing)."""
    sc = c.sim_check or {}
    if gated_only and sc.get("gate", "improve") != "improve":
        return None
    return sc.get("pooled_ratio")


SIM_DISTINCT_RATIO = 0.8
"""Two candidates with the same held-out torque are still told apart by the simulated held-out motion when one's
pooled error ratio is below 0.8 of the other's (not for the pairs of :data:`SIM_BLIND`)."""


def _sim_distinct(a: Candidate, b: Candidate) -> bool:
    if any({a.effect, b.effect} <= g for g in SIM_BLIND):
        return False
    ra, rb = _sim_ratio(a, gated_only=True), _sim_ratio(b, gated_only=True)
    if ra is None or rb is None:
        return False
    return min(ra, rb) < SIM_DISTINCT_RATIO * max(ra, rb)


def _nesting(c: Candidate):
    n = NESTED.get(c.effect)
    if n is None and c.fitted is not None:
        g = getattr(type(c.fitted), "generalizes", None)
        n = tuple(g) if g else None
    return n


def _nests(a: Candidate, b: Candidate) -> bool:
    """Does ``a``'s effect contain ``b``'s as a special case (the same effect counts: add vs retune)?"""
    if a.effect == b.effect:
        return _n_on_joints(b, set(a.joints) | set(b.joints)) < _n_on_joints(a, set(a.joints) | set(b.joints))
    n = _nesting(a)
    return bool(n) and b.effect == n[0]


def _reduces_to_simpler(c: Candidate) -> bool:
    """Is the general candidate ``c`` indistinguishable from its simpler special case: does the 95 % interval of the
    parameter that separates them contain the separating value on every joint it acts on?"""
    n = _nesting(c)
    if not n or n[1] is None:
        return False
    iv = c.intervals.get(n[1])
    cis = [iv.get(j) for j in (c.joints or list(iv))] if isinstance(iv, dict) else [iv]
    return all(ci is None or ci[0] <= n[2] for ci in cis)


REMAINING_FLOOR = 1e-4
"""Held-out remaining error fraction below which two candidates' remainders count as equal (a joint explained to
0.01 % by both does not separate them)."""


def _general_wins(general: Candidate, simple: Candidate, tol: float = PARSIMONY_TOL) -> bool:
    """Does the general candidate beat the simpler one it contains on every count: it leaves more than ``tol`` less
    held-out error joint by joint (:func:`_remaining_ratio`) **and** its delta BIC is lower by :data:`DECISIVE_BIC`
    or more; its simulated motion, when both were simulated, is no worse (:func:`_simulates_no_worse`); and it does not
    reduce to the simpler one (:func:`_reduces_to_simpler`)? Either torque count alone is not
    enough: a few per cent less on a joint explained to 1 % moves the ratio with no evidence behind it, and on long
    logs a misfit of the simpler law moves the BIC by tens."""
    return (not _reduces_to_simpler(general) and _remaining_ratio(simple, general) > 1 + tol and
            general.delta_bic <= simple.delta_bic - DECISIVE_BIC and _simulates_no_worse(general, simple))


def _simulates_no_worse(general: Candidate, simple: Candidate) -> bool:
    """When both were simulated (:func:`_simulation_checks`): is the general candidate's simulated held-out motion
    error no worse than the simpler one's, within the 2 % of :data:`SIM_MIN_GAIN` (paired windows)? The torque
    evidence for the extra freedom is overruled when the motion it predicts is worse. Measured on the generalization
    benchmark's tuning seeds: on a pendulum with a rotor inertia, elasticity (a 1.6 mrad/N m spring, about the
    encoder's 1.5 mrad step) removed 95 % of the held-out torque error against armature's 91 % while its simulation
    was worse (0.229 vs 0.191 of the starting model's); on 18 of the 19 elastic or backlashed drives the general
    effect simulated 5-100 % closer than the rotor inertia (the 19th, a backlash whose fitted gap was zero,
    simulated the same). Not "closer": on the toolkit's own elastic arm both simulate alike (0.0461) while elasticity
    removes 99 % of the torque error and armature 63 %. True when either was not simulated, and when the general
    candidate is not a transmission."""
    if general.kind != "transmission":  # friction laws: their simulated errors scatter by tens of per cent (a true
        return True                     # Stribeck law on the 3-DOF benchmark arm: 0.42 of no friction's, Coulomb 0.32)
    rg, rs = _sim_ratio(general), _sim_ratio(simple)
    return rg is None or rs is None or SIM_MIN_GAIN * rg <= rs


def _remaining_ratio(simple: Candidate, general: Candidate) -> float:
    """How much more held-out error ``simple`` leaves than ``general``: the geometric mean, over the joints either
    acts on, of the ratio of their remaining error fractions (each plus :data:`REMAINING_FLOOR`). Joint by joint, so
    a joint neither explains (a yaw axis with little load) does not hide a 20-fold difference on the joints where
    the general effect acts; 1 when they leave the same."""
    js = sorted(set(simple.joints) | set(general.joints))
    if not js:
        return ((1 - simple.heldout_error_reduction + REMAINING_FLOOR) /
                (1 - general.heldout_error_reduction + REMAINING_FLOOR))
    rs = [(1 - simple.per_joint_reduction.get(j, 0.0) + REMAINING_FLOOR) /
          (1 - general.per_joint_reduction.get(j, 0.0) + REMAINING_FLOOR) for j in js]
    return float(np.exp(np.mean(np.log(np.maximum(rs, 1e-12)))))


def _n_on_joints(c: Candidate, joints) -> int:
    """Parameters a candidate uses on ``joints`` (the two compared candidates' significant joints):
    shared ones plus its per-joint ones there (a retune of a four-joint effect that is off on one
    joint counts that joint only)."""
    names = c.fitted.theta_names() if c.fitted is not None else []
    if not names or not joints:
        return c.n_params
    return sum(1 for n in names if "[" not in n or n[n.index("[") + 1:-1] in joints)


def _candidate(fit: FitResult, action, b, base_r, train, test, w, joints, min_reduction, t0,
               bic_scale: float = 1.0) -> Candidate:
    """Score a fitted effect on the held-out samples ``test`` and apply the acceptance checks. ``bic_scale``
    multiplies delta BIC (a cross-validated score over 3 folds is put on one fold's scale)."""
    e = fit.effects[0]
    k = len(fit.theta)
    red, per, dbic, tr_red, sig_joints, max_red, dbic_data = _score(b, base_r, fit.residual, train, test, w, k,
                                                                    joints, list(e.joints), min_reduction)
    dbic, dbic_data = dbic * bic_scale, dbic_data * bic_scale
    accepted = bool(dbic < ACCEPT_BIC and max_red >= min_reduction)
    ints = fit.intervals()[e.name]
    all_null, null_notes = null_in_interval(e, ints, b.ctx, b.u_held, sig_joints or None)  # the commands as received
    rejected = []
    if accepted and all_null:
        accepted = False
        rejected.append("every fitted parameter's 95 % interval contains its no-effect value: " + "; ".join(null_notes))
    contribution = _contribution(b, base_r, fit.residual, test)
    if accepted and max(contribution.values(), default=0.0) < MIN_CONTRIBUTION:
        accepted = False
        rejected.append(f"the torque it explains is below {100 * MIN_CONTRIBUTION:g} % of the logged torque on every "
                        f"joint (at most {100 * max(contribution.values(), default=0.0):.2g} %): too small to matter")
    per_run = _per_run_reduction(b, base_r, fit.residual, test, w)
    worse = [r for r, x in per_run.items() if not x > 0]
    if accepted and worse:
        accepted = False
        rejected.append(f"it does not hold on the held-out run(s) {', '.join(worse)} (held-out error not reduced there)")
    return Candidate(effect=e.name, action=action, joints=sig_joints, params=_param_dict(e), intervals=ints,
                     heldout_error_reduction=red, per_joint_reduction=per, delta_bic=dbic,
                     train_error_reduction=float(tr_red), n_params=k, accepted=accepted,
                     evidence=dict(_evidence(e, b, base_r, fit.residual, test, joints),
                                   contribution_of_torque_rms=contribution), fitted=e,
                     seconds=time.perf_counter() - t0, unidentifiable=list(fit.unidentifiable),
                     kind=type(e).kind, rejected_because=rejected, null_in_interval=null_notes,
                     per_run_reduction=per_run, outliers=fit.outliers, residual=fit.residual,
                     delta_bic_data=dbic_data)


MIN_CONTRIBUTION = 0.002
"""An accepted effect must change the held-out torque by at least 0.2 % of the joint's RMS logged torque on some joint
(RMS of the change its fit makes to the residual): on clean, finely logged data a statistically "strong" friction of
a thousandth of a newton metre (the simulators' integrators disagreeing) is not a missing effect. Measured on the
generalization benchmark's tuning seeds 0-1: the clean-data false positives this floor removes explained 0.02 % and
0.15 %; real lags of 6.9-10 ms on the double pendulum explain 0.3-0.44 % (a floor of 0.5 % refused them)."""


SILENT_FRACTION = 0.1
"""A candidate is *silent on the held-out blocks* when it explains at least ``min_reduction`` of the training blocks'
error and the torque its fit changes on the held-out blocks (RMS, joints weighted) is below this fraction of what it
changes on the training blocks (:func:`_heldout_activity`): a torque limit reached only at peaks of the excitation that
all fall in training blocks (a periodic excitation of about 3 s aliases with the every-third-second split). That split
has no power to test it, so it is scored by 3-fold cross-validation instead (:func:`_cross_validated`)."""


def _heldout_activity(c: Candidate, base_r, train, test, w) -> float:
    """RMS of the torque change ``c``'s fit makes on the held-out blocks over that on the training blocks (joints
    weighted); inf when it changes nothing on the training blocks. ``c`` explaining the training blocks with an activity
    below :data:`SILENT_FRACTION` is *silent on the held-out blocks*: they cannot test it."""
    if c.residual is None:
        return math.inf
    d = (base_r - c.residual) * w
    act_train = float(np.sqrt(np.mean(d[train] ** 2)))
    return float(np.sqrt(np.mean(d[test] ** 2))) / act_train if act_train > 0 else math.inf


def _joints_it_helps(c: Candidate, e: Effect) -> list[str] | None:
    """The joints of ``e`` whose held-out error ``c`` (``e`` fitted) lowers, when they are only some of them and ``e``
    has per-joint parameters to refit there (joint selection); else None."""
    helps = [j for j in e.joints if c.per_joint_reduction.get(j, 0.0) > 0.0]
    if helps and len(helps) < len(e.joints) and any(p.per_joint for p in type(e).params):
        return helps
    return None


def _cross_validated(c: Candidate, fit: FitResult, activity: float, b: Bundle, model: Model, base_r, train, test, w,
                     joints, min_reduction, max_nfev, robust, t0, every: int = 3) -> Candidate:
    """``c`` scored by ``every``-fold cross-validation over the 1 s blocks (:meth:`Bundle.fold`): the effect is refitted
    from scratch without each other fold's blocks and predicts them; the folds' held-out residuals, pooled, are scored
    like one held-out set, and delta BIC is put on one fold's scale (times the standard held-out samples / all held-out
    samples). Where that makes a joint worse (a torque limit fitted without a fold's peaks clips them), the effect is
    cross-validated again on the joints it helps, as the standard split's joint selection does, and the better of the
    two by held-out reduction is kept. The simulation check then runs each fold's fit on its own held-out windows.
    Parameters, intervals and the training reduction stay those of the standard split's fit; ``activity`` is
    :func:`_heldout_activity` of ``c``."""
    cls = type(c.fitted)

    def fresh(js):
        e = cls.on_model(b.ctx, list(js))
        return e.sharing(sorted(c.fitted.shared)) if c.fitted.shared else e

    def scored(std_fit: FitResult) -> tuple[Candidate, list]:
        cv_r = np.array(std_fit.residual, copy=True)
        folds, union = [], np.zeros_like(test)
        for k in range(every):
            tr_k, te_k = b.fold(k, every=every)
            if k == every - 1:
                fk = std_fit
            else:
                e = fresh(std_fit.effects[0].joints)
                fk = fit_effects(b, [e], model.effects, b.fit_rows(tr_k), w, order=list(model.effects) + [e],
                                 max_nfev=max_nfev, robust=robust)
                cv_r[te_k] = fk.residual[te_k]
            folds.append((te_k, fk.effects[0]))
            union |= te_k
        out = _candidate(dataclasses.replace(std_fit, residual=cv_r), c.action, b, base_r, train, union, w, joints,
                         min_reduction, t0, bic_scale=float(test.sum()) / max(float(union.sum()), 1.0))
        return out, folds

    out, folds = scored(fit)
    helps = _joints_it_helps(out, c.fitted)
    if helps:
        e = fresh(helps)
        sub = fit_effects(b, [e], model.effects, b.fit_rows(train), w, order=list(model.effects) + [e],
                          max_nfev=max_nfev, robust=robust)
        out2, folds2 = scored(sub)
        if out2.heldout_error_reduction > out.heldout_error_reduction:
            out, folds = out2, folds2
    out.train_error_reduction = c.train_error_reduction
    out.cross_validated = {"heldout_activity_ratio": activity, "folds": every}
    out.cv_folds = folds
    return out


def _contribution(b: Bundle, base_r, new_r, test) -> dict:
    """Per joint: RMS of the held-out change a candidate makes to the residual, as a fraction of the RMS logged
    torque."""
    d = (base_r - new_r)[test]
    rms_u = np.maximum(np.asarray(b.torque_rms, float), 1e-12)
    return {j: float(x) for j, x in zip(b.ctx.joints, np.sqrt(np.mean(d ** 2, axis=0)) / rms_u)}


def _per_run_reduction(b: Bundle, base_r, new_r, test, w) -> dict:
    """Held-out error reduction (pooled, joints weighted alike) on each held-out whole run; empty for one run."""
    out = {}
    ri = b.meas.run_index()
    names = b.meas.run_names or ()
    for k in b.heldout_runs():
        m = test & (ri == k)
        if not m.any():
            continue
        sb = float(np.sum((base_r[m] * w) ** 2))
        out[names[k] if k < len(names) else f"run {k}"] = 1.0 - float(np.sum((new_r[m] * w) ** 2)) / max(sb, 1e-300)
    return out


def _off_parameters(e: Effect, fit: FitResult) -> list[dict]:
    """Parameters whose refit value lies outside the nominal value's 95 % interval (and > 5 % off)."""
    new = fit.effects[0]
    out, k = [], 0
    for p in e.params:
        js = e.value_joints(p)
        old_v = np.atleast_1d(e.values[p.name])
        new_v = np.atleast_1d(new.values[p.name])
        for i, j in enumerate(js):
            s = fit.std[k]
            k += 1
            a, b_ = float(old_v[i]), float(new_v[i])
            if abs(b_ - a) > 1.96 * s and abs(b_ - a) > 0.05 * max(abs(a), 1e-9):
                out.append({"parameter": p.name, "joint": j or "all", "nominal": a, "fitted": b_,
                            "ci95": float(1.96 * s), "unit": p.unit})
    return out
