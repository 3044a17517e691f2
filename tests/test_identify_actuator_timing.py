"""A held command through a lag or a delay, as the residual and the simulation see it, against closed forms.

The drive holds each logged command for one sample period ``dt``. The central second difference at sample k spans
``[t_k - dt, t_k + dt]`` with triangle weights, so what it sees of the applied torque ``a(t)`` is
``int a(t) (dt - |t - t_k|) / dt^2 dt``. For a unit step held from ``t_j`` these integrals have closed forms (below).
"""

import math

import numpy as np
import pytest

from huminitive_env.identify import Model
from huminitive_env.identify.effects import get_effect
from huminitive_env.identify.residual import _held_chain, hold_substeps
from huminitive_env.identify.sim import Plant

DT = 0.01     # 100 Hz log: the case where the sub-sample shape matters
J0 = 5        # the step is held from sample J0 on


def _triangle_seen(k: int, a_of_t) -> float:
    """The second difference's view of a(t) at sample k, by fine quadrature (1e5 points per period)."""
    t = np.linspace((k - 1) * DT, (k + 1) * DT, 200_001)
    w = (DT - np.abs(t - k * DT)) / DT ** 2
    return float(np.trapezoid(w * a_of_t(t), t))


def _chain(name, values, u):
    model = Model()
    e = get_effect(name).on_model(model.ctx).with_values(values)
    return _held_chain(u, [(e, e.values)], DT, model.ctx), model.ctx.n_joints


@pytest.fixture
def step():
    nj = Model().ctx.n_joints
    u = np.zeros((20, nj))
    u[J0:] = 1.0
    return u


def test_plain_hold_is_the_mean_of_the_two_periods(step):
    """No effect: the weights reduce to (u[k-1] + u[k]) / 2 (the hold the residual always assumed); a memoryless torque
    limit needs no sub-steps, a lag 8 at 100 Hz and none at 1 kHz."""
    ctx = Model().ctx
    lag = get_effect("lag").on_model(ctx)
    assert [hold_substeps(dt, [(lag, lag.values)]) for dt in (0.01, 0.004, 0.002, 0.001)] == [8, 4, 2, 1]
    sat = get_effect("saturation").on_model(ctx)
    assert hold_substeps(0.01, [(sat, sat.values)]) == 1 and hold_substeps(0.01, [(sat, sat.values), (lag, {})]) == 8
    out = _held_chain(step, [(sat, {"limit_nm": np.full(len(sat.joints), 1e3)})], DT, Model().ctx)
    ref = np.concatenate([step[:1], 0.5 * (step[1:] + step[:-1])])
    np.testing.assert_allclose(out, ref, atol=1e-15)


@pytest.mark.parametrize("T", [0.003, 0.0094, 0.03])
def test_lag_of_a_held_step_matches_the_continuous_lag(step, T):
    """Continuous lag of a step at t_j: a(t) = 1 - exp(-(t - t_j) / T). The fine grid with the exact
    zero-order-hold discretisation and midpoint triangle weights: within 2e-3 of the step (quadrature of the
    triangle on 8 sub-steps; T as short as 0.3 dt)."""
    nj = step.shape[1]
    out, _ = _chain("lag", {"time_constant_s": np.full(nj, T)}, step)

    def a(t):
        s = t - J0 * DT
        return np.where(s > 0, -np.expm1(-np.maximum(s, 0) / T), 0.0)

    ref = np.array([_triangle_seen(k, a) for k in range(1, len(step))])
    np.testing.assert_allclose(out[1:, 0], ref, atol=2e-3)
    # and the old model, backward Euler at the sample rate applied to the hold mean, was off by far more
    alpha = DT / (T + DT)
    hold = np.concatenate([step[:1, 0], 0.5 * (step[1:, 0] + step[:-1, 0])])
    be = np.zeros_like(hold)
    for k in range(1, len(hold)):
        be[k] = be[k - 1] + alpha * (hold[k] - be[k - 1])
    assert np.max(np.abs(be[1:] - ref)) > 20 * np.max(np.abs(out[1:, 0] - ref))


@pytest.mark.parametrize("frac", [0.25, 0.5, 1.0, 1.5])
def test_delay_of_a_held_step_matches_the_closed_form(step, frac):
    """A delay d = (m + f) dt of a held step: the second difference sees the weights (1-f)^2/2, 1/2 + f - f^2 and
    f^2/2 on u[k-m], u[k-m-1], u[k-m-2] (exact on the grid when d is a multiple of dt / 8)."""
    d = frac * DT
    out, _ = _chain("delay", {"delay_s": d}, step)
    ref = np.array([_triangle_seen(k, lambda t: (t >= J0 * DT + d).astype(float)) for k in range(1, len(step))])
    np.testing.assert_allclose(out[1:, 0], ref, atol=1e-5)
    m, f = int(math.floor(frac)), frac - math.floor(frac)
    w = {J0 + m: (1 - f) ** 2 / 2, J0 + m + 1: (1 - f) ** 2 / 2 + 0.5 + f - f * f}
    for k, v in w.items():
        assert out[k, 0] == pytest.approx(v, abs=1e-12)


def test_plant_steps_a_lag_every_physics_step():
    """The simulation's applied torque per sample (its mean over the physics steps of the held sample) follows the
    continuous lag's sample mean within backward Euler's half-step lead (h / 2T of the step); stepping the lag once
    per sample, as before, was off by more than that."""
    model = Model()
    nj = model.ctx.n_joints
    T = 0.02
    lag = get_effect("lag").on_model(model.ctx).with_values({"time_constant_s": np.full(nj, T)})
    plant = Plant(model.with_effects([lag]), DT)
    assert plant.substeps > 1
    h = DT / plant.substeps
    n = 8
    u = np.zeros((n, nj))
    u[1:, 0] = 0.2  # small: the arm barely moves in 80 ms
    rec = plant.run(n, torque=u, q0=model.ctx.home)
    k = np.arange(1, n)  # sample k applies over [t_k, t_k+1); the step starts at t_1
    s0, s1 = (k - 1) * DT, k * DT
    mean = 0.2 * (1 - T / DT * (np.exp(-s0 / T) - np.exp(-s1 / T)))
    err = np.abs(rec.applied[1:, 0] - mean)
    assert err.max() < 0.2 * h / (2 * T) * 1.05
    per_sample = 0.2 * (1 - (T / (T + DT)) ** k)  # the old per-sample backward Euler
    assert np.abs(per_sample - mean).max() > 2 * err.max()


def _lag_seen_closed_form(dt, T, f):
    """Frequency response (command -> what the second difference sees) of a continuous lag T of a held command:
    with r = dt / T, phi = exp(-r), A = (1 - phi - r phi) / r^2, B = (1 - phi) / r - A and the state at each period's
    start y = (1 - phi) z^-1 / (1 - phi z^-1), H = 1/2 - B + (1/2 - A) z^-1 + (B + A z^-1) y."""
    zi = np.exp(-1j * 2 * np.pi * f * dt)
    r = dt / T
    phi = np.exp(-r)
    A = (1 - phi - r * phi) / r ** 2
    B = (1 - phi) / r - A
    y = (1 - phi) * zi / (1 - phi * zi)
    return (0.5 - B) + (0.5 - A) * zi + (B + A * zi) * y


@pytest.mark.parametrize("dt,T", [(0.01, 0.0094), (0.004, 0.004), (0.001, 0.0063)])
def test_lag_frequency_response_up_to_the_filter_cutoff(dt, T):
    """Up to 8 Hz (the residual's default cutoff) the fine-grid lag's response is within 0.5 % of the lag effect's
    own size (|H - hold|) of the closed form; the old backward Euler at the sample rate on the hold mean was off by
    more than 1.5 % (16.7 % at 100 Hz)."""
    model = Model()
    nj = model.ctx.n_joints
    lag = get_effect("lag").on_model(model.ctx).with_values({"time_constant_s": np.full(nj, T)})
    n, k0 = 600, 10
    u = np.zeros((n, nj))
    u[k0] = 1.0
    h = _held_chain(u, [(lag, lag.values)], dt, model.ctx)[:, 0]  # impulse response (it is linear)
    f = np.linspace(0.1, 8.0, 80)
    k = np.arange(n) - k0
    H_fine = np.array([np.sum(h * np.exp(-1j * 2 * np.pi * x * dt * k)) for x in f])
    H = _lag_seen_closed_form(dt, T, f)
    zi = np.exp(-1j * 2 * np.pi * f * dt)
    size = np.sqrt(np.mean(np.abs(H - (1 + zi) / 2) ** 2))
    assert np.sqrt(np.mean(np.abs(H_fine - H) ** 2)) < 0.005 * size
    a = dt / (T + dt)
    H_old = a / (1 - (1 - a) * zi) * (1 + zi) / 2
    assert np.sqrt(np.mean(np.abs(H_old - H) ** 2)) > 0.015 * size
