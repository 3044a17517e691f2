"""Seeded episode runs of a policy on Huminitive-PickPlace-v0 (or -PickRotatePlace-v0) and their
summary statistics.

Any object with ``predict(obs, deterministic=True) -> (action, state)`` is a policy here: the
PID baseline and Stable-Baselines3 models alike. Episode ``i`` of a run with seed ``S`` is
reset with seed ``S + i``, so two policies evaluated with the same seed meet the same starts
and targets.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

import gymnasium as gym
import numpy as np

__all__ = ["EpisodeResult", "EpisodeTrace", "run_episode", "run_episodes", "summarize", "mean_ci95"]

ENV_ID = "Huminitive-PickPlace-v0"


@dataclass
class EpisodeResult:
    seed: int
    object: str
    success: bool
    broken: bool
    bruised: bool
    steps: int
    cycle_time_s: float
    peak_contact_force_n: float
    placement_error_m: float
    joint_energy_j: float
    episode_return: float
    turn_error_rad: float = math.nan
    """|turn error| at the episode's end (Huminitive-PickRotatePlace-v0; NaN for the plain task) [rad]."""


@dataclass
class EpisodeTrace:
    """Per env step: time [s], arm joint friction and control torques [N m], tool point [m],
    pad normal forces [N] (rows are env steps; friction is that of the step's last substep)."""

    t_s: list = field(default_factory=list)
    friction_torque_nm: list = field(default_factory=list)
    control_torque_nm: list = field(default_factory=list)
    tool_pos_m: list = field(default_factory=list)
    pad_force_n: list = field(default_factory=list)

    def as_arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in asdict(self).items()}


def run_episode(env: gym.Env, policy, seed: int, trace: EpisodeTrace | None = None) -> EpisodeResult:
    """Run one episode to termination or truncation; optionally record a trace."""
    obs, info = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    base = env.unwrapped
    total, steps = 0.0, 0
    while True:
        action, _ = policy.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        steps += 1
        if trace is not None:
            d, sim = base.data, base.sim
            trace.t_s.append(float(info["cycle_time"]))
            trace.friction_torque_nm.append(sim.arm.friction_torques())
            trace.control_torque_nm.append(d.ctrl[sim.arm.actuators].copy())
            trace.tool_pos_m.append(obs[46:49].astype(float))
            trace.pad_force_n.append(obs[24:27].astype(float))
        if terminated or truncated:
            break
    return EpisodeResult(
        seed=seed, object=str(info["object"]), success=bool(info["is_success"]), broken=bool(info["object_broken"]),
        bruised=bool(info["object_bruised"]), steps=steps, cycle_time_s=float(info["cycle_time"]),
        peak_contact_force_n=float(info["peak_contact_force"]), placement_error_m=float(info["placement_error"]),
        joint_energy_j=float(info["joint_energy"]), episode_return=total,
        turn_error_rad=abs(float(info.get("turn_error", math.nan))),
    )


def run_episodes(policy_factory: Callable[[], object], episodes: int, seed: int = 0,
                 env_kwargs: dict | None = None, env: gym.Env | None = None,
                 env_id: str = ENV_ID) -> list[EpisodeResult]:
    """``episodes`` seeded episodes (seeds ``seed .. seed + episodes - 1``) of one policy
    (on ``env``, or on a new ``gym.make(env_id, **env_kwargs)``)."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    own = env is None
    env = env if env is not None else gym.make(env_id, **(env_kwargs or {}))
    try:
        policy = policy_factory()
        return [run_episode(env, policy, seed + i) for i in range(episodes)]
    finally:
        if own:
            env.close()


def mean_ci95(values: Sequence[float]) -> tuple[float, float]:
    """Mean and half-width of its 95 % confidence interval (Student t; 0 for n < 2)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return math.nan, math.nan
    if x.size < 2:
        return float(x.mean()), 0.0
    from scipy import stats

    half = stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size)
    return float(x.mean()), float(half)


def wilson_ci95(successes: int, n: int) -> tuple[float, float]:
    """Wilson score 95 % interval of a rate (low, high)."""
    if n == 0:
        return math.nan, math.nan
    z = 1.959963984540054
    p = successes / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return centre - half, centre + half


def summarize(results: Sequence[EpisodeResult]) -> dict:
    """Success rate (Wilson 95 % CI), damage counts, and means (t 95 % CI) of the metrics.

    Cycle time and placement error are averaged over successful episodes only (a failed
    episode has no cycle time); the others over all episodes.
    """
    n = len(results)
    ok = [r for r in results if r.success]
    lo, hi = wilson_ci95(len(ok), n)
    out = {
        "episodes": n,
        "success_rate": len(ok) / n if n else math.nan,
        "success_rate_ci95": [lo, hi],
        "broken": sum(r.broken for r in results),
        "bruised": sum(r.bruised for r in results),
    }
    for key, rows, attr in (
        ("cycle_time_s", ok, "cycle_time_s"),
        ("placement_error_m", ok, "placement_error_m"),
        ("peak_contact_force_n", results, "peak_contact_force_n"),
        ("joint_energy_j", results, "joint_energy_j"),
    ):
        m, h = mean_ci95([getattr(r, attr) for r in rows])
        out[key] = m
        out[f"{key}_ci95"] = h
    turns = [r.turn_error_rad for r in results if math.isfinite(r.turn_error_rad)]
    if turns:  # the in-grasp rotation task: |turn error| at the end, over all episodes
        out["turn_error_rad"], out["turn_error_rad_ci95"] = mean_ci95(turns)
        out["turn_error_rad_max"] = float(max(turns))
    return out
