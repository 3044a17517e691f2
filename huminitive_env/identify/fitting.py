"""Least-squares fits of effect parameters on the inverse-dynamics residual.

The optimiser is :func:`scipy.optimize.least_squares` (trust-region reflective, bounds from
each :class:`~huminitive_env.identify.effects.Param`). Why not ``mujoco.sysid``: its
optimiser fits parameters of a *rollout* residual (simulate, compare sensors), which is the
slow path here (a 30 s rollout per evaluation); the screening of a dozen candidate effects on
the inverse-dynamics residual needs thousands of cheap, vectorised residual evaluations,
custom block-sparse Jacobians and the stiction clamp, which fit scipy's interface directly.
(In this environment ``mujoco.sysid`` also lacks its ``absl`` dependency.) The interval
computation follows the same recipe as ``mujoco.sysid.calculate_intervals``: the Gauss-Newton
covariance ``s^2 (J^T J)^-1`` at the optimum, here inflated by the residual's integrated
autocorrelation time because the smoothed residual's samples are not independent.

Weights: each joint's residual is divided by the RMS of the starting model's residual on
that joint (training samples), so every joint counts alike whatever its torque scale.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.optimize import least_squares, lsq_linear

from huminitive_env.identify.effects import Effect
from huminitive_env.identify.residual import Bundle

__all__ = ["FitResult", "fit_effects", "integrated_time", "bic_delta", "single_blas_thread", "on_single_blas_thread",
           "robust_loss", "outliers", "HEAVY_TAIL_KURTOSIS"]


def single_blas_thread():
    """A context in which BLAS/LAPACK use one thread (``threadpoolctl``). The fits' matrices are small (about
    10,000 x 14): threads only add contention; measured on 2 shared cores, a 7-DOF ``diagnose`` took 6.7-8.1 s CPU
    with one thread against 11-12.8 s with two (``python bench/bench_identify.py --only-7dof``)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a dependency; without it the BLAS default applies
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def on_single_blas_thread(fn):
    """Decorator: run ``fn`` inside :func:`single_blas_thread`."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with single_blas_thread():
            return fn(*args, **kwargs)

    return wrapper

SEPARABLE = {"coulomb", "viscous", "stribeck", "armature", "lag", "saturation"}
"""Effects whose parameter on joint j changes only joint j's residual (cheap block Jacobian)."""


@dataclass
class FitResult:
    effects: list[Effect]
    """The free effects with fitted values (copies)."""
    theta: np.ndarray
    names: list[str]
    std: np.ndarray
    """Standard error of each parameter (autocorrelation-corrected)."""
    residual: np.ndarray
    """Residual of the fitted model, all samples ``(n, nj)`` (unweighted)."""
    cost: float
    nfev: int
    success: bool
    at_bound: list[str] = field(default_factory=list)
    tau: float = 1.0
    unidentifiable: list[str] = field(default_factory=list)
    """Parameters the data do not constrain (kept at their starting value, interval None)."""
    outliers: dict | None = None
    """With a robust loss: the rows it down-weighted (:func:`outliers`)."""
    collinear: list = field(default_factory=list)
    """Groups of parameters the data see only in combination (e.g. a torque gain and a mass scale on one link):
    each is reported unidentifiable (:data:`COLLINEAR_RCOND`)."""

    def intervals(self, z: float = 1.96) -> dict[str, dict]:
        """95 % intervals per effect and parameter: ``{effect: {param: {joint: [lo, hi]}}}``
        (``None`` for an unidentifiable parameter), cut to the parameter's bounds (a value pinned at a bound
        has a one-sided interval)."""
        out, k = {}, 0

        def ci(v, s, p):
            if not np.isfinite(s):
                return None
            return [float(max(v - z * s, p.lower)), float(min(v + z * s, p.upper))]

        for e in self.effects:
            d = {}
            for p in e.params:
                cis = [ci(self.theta[k + i], self.std[k + i], p) for i in range(len(e.value_joints(p)))]
                k += len(cis)
                if not p.per_joint:
                    d[p.name] = cis[0]
                elif p.name in e.shared:  # one value on every joint: the same interval on each
                    d[p.name] = {j: (None if cis[0] is None else list(cis[0])) for j in e.joints}
                else:
                    d[p.name] = dict(zip(e.joints, cis))
            out[e.name] = d
        return out


def integrated_time(r: np.ndarray, max_lag: int = 200) -> float:
    """Integrated autocorrelation time of a residual (mean over columns), summed to the first
    non-positive autocorrelation; 1 for white noise."""
    r = np.atleast_2d(r.T).T
    taus = []
    for col in r.T:
        x = col - col.mean()
        v = float(np.dot(x, x))
        if v <= 0 or len(x) < 10:
            taus.append(1.0)
            continue
        n = len(x)
        f = np.fft.rfft(x, 2 * n)
        ac = np.fft.irfft(f * np.conj(f))[:min(max_lag, n - 1)] / v
        s = 1.0
        for a in ac[1:]:
            if a <= 0:
                break
            s += 2 * a
        taus.append(s)
    return float(np.clip(np.mean(taus), 1.0, 100.0))


def bic_delta(sse_new: np.ndarray, sse_base: np.ndarray, n: int, k: int, tau: float) -> float:
    """Delta BIC of a model with ``k`` extra parameters, per-joint Gaussian noise, ``n`` samples
    per joint worth ``n / tau`` independent ones."""
    n_eff = max(n / tau, 2.0)
    ratio = np.maximum(sse_new, 1e-300) / np.maximum(sse_base, 1e-300)
    return float(n_eff * np.sum(np.log(ratio)) + k * np.log(n_eff * len(sse_base)))


def _natural_sizes(b: Bundle, e: Effect) -> list[float]:
    """Per position of ``e.theta()``: the parameter's natural size on its joint (``Bundle.parameter_scales`` of its
    :attr:`Param.scale`; 1 without one). A Jacobian column times it is the residual's change for a change of the
    parameter by its joint's own scale: 1 kg m^2 of rotor inertia is large on a wrist and small on a shoulder."""
    scales = b.parameter_scales()
    out = []
    for p in e.params:
        if p.per_joint:
            s = scales.get(p.scale) if p.scale else None
            sizes = list(s[e.idx(b.ctx)]) if s is not None else [1.0] * len(e.joints)
            out += [float(np.mean(sizes))] if p.name in e.shared else sizes
        else:
            out.append(1.0)
    return out


def _weak_columns(J: np.ndarray, groups, rel: float) -> np.ndarray:
    """Columns the data do not constrain: zero, or (after the group's factors, e.g. a length scale that makes a
    first moment comparable with a mass) at most ``rel`` of the strongest column of their group."""
    norms = np.linalg.norm(J, axis=0)
    weak = np.zeros(J.shape[1], bool)
    for cols, fac in groups:
        f = np.ones(len(cols)) if fac is None else np.asarray(fac, float)
        scaled = norms[cols] * f
        ref = scaled.max()
        for c, sc in zip(cols, scaled):
            weak[c] = norms[c] == 0.0 or sc <= rel * ref
    return weak


COLLINEAR_RCOND = 1e-3
"""A fit's Jacobian (columns scaled to unit norm) whose smallest singular value is below 1e-3 of the largest has a
direction the data do not see: the parameters with a share of at least 0.3 in that direction are reported
together as collinear (unidentifiable alone)."""


def _collinear_sets(J: np.ndarray, rcond: float = COLLINEAR_RCOND) -> list[list[int]]:
    if J.shape[1] < 2:
        return []
    norms = np.linalg.norm(J, axis=0)
    ok = norms > 0
    if int(ok.sum()) < 2 or J.shape[0] < 2:
        return []
    Jn = J[:, ok] / norms[ok]
    _, sv, vt = np.linalg.svd(Jn, full_matrices=False)
    if not sv.size or sv[0] <= 0:
        return []
    idx = np.flatnonzero(ok)
    out = []
    for k in np.flatnonzero(sv < rcond * sv[0]):
        grp = [int(idx[i]) for i in np.flatnonzero(np.abs(vt[k]) >= 0.3)]
        if len(grp) > 1:
            out.append(grp)
    return out


def _solve(fun, jac, J0, x0, lo, hi, eps_in, frozen, gn_steps, max_nfev, loss="linear", f_scale=1.0):
    """Bounded least squares over the non-frozen parameters (frozen ones stay at ``x0``)."""
    act = np.flatnonzero(~frozen)

    def embed(xs):
        x = x0.copy()
        x[act] = xs
        return x

    fun_a = lambda xs: fun(embed(xs))  # noqa: E731
    jac_a = lambda xs: jac(embed(xs))[:, act]  # noqa: E731
    lo_a, hi_a = lo[act], hi[act]
    # Gauss-Newton pre-steps with bounds (exact for effects linear in their parameters), so that
    # the trust-region solver starts near the optimum instead of growing its radius from x0.
    xs = x0[act]
    f_start = fun_a(xs)
    cost_start = float(f_start @ f_start)
    for it in range(gn_steps if len(act) else 0):
        Ja = J0[:, act] if it == 0 else jac_a(xs)
        step = lsq_linear(Ja, -f_start, bounds=(lo_a - xs, hi_a - xs), method="bvls" if Ja.shape[1] <= 12
                          else "trf", lsmr_tol="auto")
        x_try = np.clip(xs + step.x, lo_a + eps_in[act], hi_a - eps_in[act])
        f_try = fun_a(x_try)
        c_try = float(f_try @ f_try)
        if c_try < cost_start:
            xs, f_start, cost_start = x_try, f_try, c_try
        else:
            break
    if len(act):
        res = least_squares(fun_a, xs, jac=jac_a, bounds=(lo_a, hi_a), method="trf", x_scale="jac", loss=loss,
                            f_scale=f_scale,
                            max_nfev=max_nfev, xtol=1e-8, ftol=1e-8)
        return embed(res.x), res.jac, float(res.cost), int(res.nfev), bool(res.success), f_start
    return x0, np.zeros((len(f_start), 0)), 0.5 * cost_start, 1, True, f_start


def fit_effects(b: Bundle, free: Sequence[Effect], fixed: Sequence[Effect], mask: np.ndarray,
                weights: np.ndarray, *, order: Sequence[Effect] | None = None, max_nfev: int = 60,
                init: str = "guess", gn_steps: int = 2, robust: dict | None = None) -> FitResult:
    """Fit the parameters of ``free`` (others fixed) on the residual's ``mask`` samples.

    ``robust`` (from :func:`robust_loss`): ``{"loss": "soft_l1", "f_scale": s}`` fits with scipy's robust loss
    (residuals beyond ``s``, in weighted units, count linearly instead of squared); ``None`` is plain least squares.

    ``order`` is the effect order of the model (actuator chains compose in it); by default
    ``fixed`` then ``free``.
    """
    order = list(order) if order is not None else list(fixed) + list(free)
    free = [e.with_values(e.values) for e in free]
    # walk the model order; free entries (in the same relative order as ``free``) get the copies
    seq = []
    fixed_ids = {id(e) for e in fixed}
    fi = iter(free)
    for e in order:
        if id(e) in fixed_ids:
            seq.append((e, None))
        else:
            seq.append((next(fi), "free"))
    sizes = [len(e.theta()) for e in free]
    lo = np.concatenate([e.bounds()[0] for e in free]) if free else np.zeros(0)
    hi = np.concatenate([e.bounds()[1] for e in free]) if free else np.zeros(0)
    x0 = []
    b.guess_mask = mask
    try:
        for e in free:
            p0 = e.initial_guess(b, dict(e.values)) if init == "guess" else dict(e.values)
            x0.append(e.with_values(p0).theta())
    finally:
        b.guess_mask = None
    x0 = np.concatenate(x0) if x0 else np.zeros(0)
    span = hi - lo
    eps_in = 1e-9 * np.maximum(span, 1.0)
    x0 = np.clip(x0, lo + eps_in, hi - eps_in)
    w = np.asarray(weights, float)

    def params_of(x):
        out, k = [], 0
        for e, s in zip(free, sizes):
            out.append(e.unpack(x[k:k + s]))
            k += s
        return out

    def active_of(x):
        ps = iter(params_of(x))
        return [(e, e.values) if tag is None else (e, next(ps)) for e, tag in seq]

    def full(x):
        return b.residual(active_of(x))

    def fun(x):
        return (full(x)[mask] * w).ravel()

    nj = b.ctx.n_joints
    # Block Jacobian for separable effects: perturb one parameter name on all joints at once.
    groups = []  # list of (columns, joint index per column or None)
    k = 0
    for e in free:
        for p in e.params:
            if p.per_joint and p.name not in e.shared:
                cols = list(range(k, k + len(e.joints)))
                groups.append((cols, list(e.idx(b.ctx)) if e.name in SEPARABLE else None))
                k += len(e.joints)
            else:
                groups.append(([k], None))
                k += 1

    def jac(x):
        r0 = full(x)[mask] * w
        J = np.zeros((r0.size, len(x)))
        for cols, jidx in groups:
            h = np.array([1e-6 * max(abs(x[c]), 1e-2 * max(span[c], 1e-6)) if np.isfinite(span[c])
                          else 1e-6 * max(abs(x[c]), 1.0) for c in cols])
            # step inwards at an upper bound
            sgn = np.where(x[cols] + h > hi[cols], -1.0, 1.0)
            if jidx is not None:
                xp = x.copy()
                xp[cols] += sgn * h
                d = (full(xp)[mask] * w - r0)
                for c, j, hh, sg in zip(cols, jidx, h, sgn):
                    col = np.zeros_like(r0)
                    col[:, j] = d[:, j] / (sg * hh)
                    J[:, c] = col.ravel()
            else:
                for c, hh, sg in zip(cols, h, sgn):
                    xp = x.copy()
                    xp[c] += sg * hh
                    J[:, c] = ((full(xp)[mask] * w - r0) / (sg * hh)).ravel()
        return J

    if len(x0) == 0:
        r = full(x0)
        return FitResult(effects=[], theta=x0, names=[], std=x0, residual=r, cost=0.0, nfev=1, success=True)
    # Parameters the data cannot see (their Jacobian column is zero, or at the optimum below 1e-3
    # of the largest column of the same parameter on other joints, e.g. an encoder offset on a
    # vertical yaw axis) stay at their starting value and are reported as unidentifiable.
    J0 = jac(x0)
    # identifiability groups (Effect.comparable_columns): per-joint parameters over their joints; shared parameters
    # an effect declares comparable (payload mass and first moments x 0.1 m) together
    wgroups, k = [], 0
    for e in free:
        natural = _natural_sizes(b, e)
        for idx, fac in e.comparable_columns():
            wgroups.append(([k + i for i in idx], [f * natural[i] for i, f in zip(idx, fac)]))
        k += len(e.theta())
    frozen = _weak_columns(J0, wgroups, 1e-9)
    for attempt in range(3):
        x, J, cost, nfev, ok, f_start = _solve(fun, jac, J0, x0, lo, hi, eps_in, frozen, gn_steps, max_nfev,
                                               **({} if robust is None else {"loss": robust["loss"],
                                                                              "f_scale": robust["f_scale"]}))
        if attempt == 2 or len(x) == 0:
            break
        Jx = jac(x)
        weak = _weak_columns(Jx, wgroups, 1e-3)
        # a parameter frozen at the start may become visible at the optimum (a payload mass seen only through the
        # inertia |h|^2 / m of a first moment fitted in the first pass): fit it then, starting from here
        thawed = frozen & ~weak & ~_weak_columns(J0, wgroups, 1e-9)
        thawed |= frozen & ~_weak_columns(Jx, wgroups, 1e-9) & ~weak
        new_frozen = (frozen & ~thawed) | (weak & ~frozen)
        if np.array_equal(new_frozen, frozen):
            break
        if thawed.any():
            x0 = np.clip(x, lo + eps_in, hi - eps_in)
            J0 = Jx
        frozen = new_frozen
    act = np.flatnonzero(~frozen)
    fitted = [e.with_values(p) for e, p in zip(free, params_of(x))]
    r_full = full(x)
    r_fit = r_full[mask]
    tau = integrated_time(r_fit)
    dof = max(J.shape[0] - len(act), 1)
    cost = float(cost)
    s2 = 2 * cost / dof
    std = np.full(len(x), np.inf)
    collinear: list[list[int]] = []
    if len(act):
        JtJ = J.T @ J
        cov = np.linalg.pinv(JtJ, rcond=1e-12) * s2 * tau
        sa = np.sqrt(np.maximum(np.diag(cov), 0.0))
        sa[np.diag(JtJ) <= 1e-300] = np.inf
        collinear = _collinear_sets(J)
        for grp in collinear:  # only a combination of these is seen: no interval for any of them alone
            sa[grp] = np.inf
        std[act] = sa
    names = []
    for e in fitted:
        names += [f"{e.name}.{n}" for n in e.theta_names()]
    at_bound = [n for n, v, l, h in zip(names, x, lo, hi) if (v - l) < 1e-6 * max(h - l, 1e-9) or
                (h - v) < 1e-6 * max(h - l, 1e-9)]
    coll_names = [[names[act[i]] for i in grp] for grp in collinear]
    out = FitResult(effects=fitted, theta=x, names=names, std=std, residual=r_full, cost=cost, nfev=nfev,
                    success=ok, at_bound=at_bound, tau=tau,
                    unidentifiable=[n for n, f in zip(names, frozen) if f] + [n for g in coll_names for n in g],
                    collinear=coll_names)
    if robust is not None:
        out.outliers = outliers(b, r_full, mask, w, robust["f_scale"])
    return out


HEAVY_TAIL_KURTOSIS = 6.0
SPIKE_FRACTION_OF_RMS = 0.5
"""A joint's logged torque has spikes when the excess kurtosis of its content above the filter cutoff (``u - S(u)``)
exceeds 6 (a Gaussian has 0) **and** that content reaches half the filtered torque's RMS. Measured: clean generated
commands (PID on stick-slip joints) reach kurtosis 38 but only 0.18 of the RMS; 40 injected spikes give kurtosis 300
and 1.9 x the RMS; the DFKI pendulum's measured torque kurtosis 24 and 14 x the RMS."""


def _excess_kurtosis(x: np.ndarray) -> np.ndarray:
    c = x - x.mean(axis=0)
    m2 = np.mean(c ** 2, axis=0)
    return np.where(m2 > 0, np.mean(c ** 4, axis=0) / np.maximum(m2, 1e-300) ** 2 - 3.0, 0.0)


def robust_loss(r_weighted: np.ndarray, torque_hf: np.ndarray | None = None, mode: str = "auto", *,
                noise_band: float | None = None, weights: np.ndarray | None = None,
                torque_rms: np.ndarray | None = None) -> dict | None:
    """Choose the loss for a fit.

    ``r_weighted``: the starting model's weighted residual on the fit rows; ``torque_hf``: the logged torque's
    content above the filter cutoff (``u - S(u)``) on the same rows, whose tails show spikes before the filter
    smears them; ``torque_rms``: the filtered torque's RMS per joint. ``mode``: ``"auto"`` (soft-L1 when some joint's
    torque has spikes, :data:`SPIKE_FRACTION_OF_RMS`), ``"soft_l1"`` / ``"huber"`` (always), ``"linear"`` (never). The
    scale ``f_scale`` is 3 noise floors: the robust standard deviation (1.4826 MAD) of ``torque_hf`` scaled into the
    filter's pass band (``noise_band``, see :func:`validation.noise_floors`) and weighted (``weights``), the largest
    over the joints; residuals within it count squared, spikes linearly. Without ``noise_band``: 3 robust standard
    deviations of ``r_weighted``. Returns ``None`` for plain least squares, else ``{"loss", "f_scale",
    "kurtosis"}``.
    """
    if mode not in ("auto", "soft_l1", "huber", "linear"):
        raise ValueError(f"loss must be auto, soft_l1, huber or linear, got {mode!r}")
    r = np.asarray(r_weighted, float)
    r = r.reshape(len(r), -1)
    spiky = np.zeros(r.shape[1], bool)
    kurt = np.zeros(r.shape[1])
    if torque_hf is not None:
        hf = np.asarray(torque_hf, float).reshape(len(r), -1)
        kurt = _excess_kurtosis(hf)
        big = np.max(np.abs(hf), axis=0) > SPIKE_FRACTION_OF_RMS * (np.asarray(torque_rms, float)
                                                                   if torque_rms is not None else np.inf)
        spiky = (kurt > HEAVY_TAIL_KURTOSIS) & big
    if mode == "linear" or (mode == "auto" and not np.any(spiky)):
        return None
    if torque_hf is not None and noise_band is not None and weights is not None:
        hf = np.asarray(torque_hf, float).reshape(len(r), -1)
        floor = 1.4826 * np.median(np.abs(hf - np.median(hf, axis=0)), axis=0) * noise_band * np.asarray(weights)
        scale = float(np.max(floor))
    else:
        scale = 1.4826 * float(np.median(np.abs(r - np.median(r, axis=0))))
    return {"loss": "soft_l1" if mode == "auto" else mode, "f_scale": 3.0 * max(scale, 1e-12),
            "kurtosis": [float(k) for k in kurt]}


def outliers(b: Bundle, r: np.ndarray, mask: np.ndarray, w: np.ndarray, f_scale: float) -> dict:
    """The fit rows a robust loss down-weighted (weighted residual beyond 3 ``f_scale``): count, per joint, where."""
    rw = np.abs(r[mask] * w)
    t = b.t[mask]
    hit = rw > 3.0 * f_scale
    rows = np.flatnonzero(hit.any(axis=1))
    where = []
    if rows.size:
        # clusters of down-weighted rows (gaps > 0.1 s start a new one)
        starts = [rows[0]] + [rows[i] for i in range(1, len(rows)) if t[rows[i]] - t[rows[i - 1]] > 0.1]
        for s0 in starts[:10]:
            where.append(float(t[s0]))
    return {"count": int(rows.size), "of_rows": int(mask.sum()), "per_joint": {j: int(x) for j, x in
                                                                               zip(b.ctx.joints, hit.sum(axis=0))},
            "first_at_t_s": where, "threshold": "weighted residual > 3 f_scale"}
