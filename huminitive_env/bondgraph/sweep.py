"""Pad-material sweep over Ks x Rd x Rf: slip, object drop and settling time per design.

Every grid point runs the Fig. 6 model from rest with the same Ks, Rd, Rf on all three
fingers (all other numbers from ``GraspParams``) and records:

* ``max_slip_m`` -- largest interface slip of any finger (object relative to pad) [m];
* ``peak_drop_m`` / ``steady_drop_m`` -- largest and final downward object displacement
  relative to the hand [m] (the paper's "displacement due to its weight");
* ``settling_time_s`` -- z-velocity settling time (2 % band) [s];
* ``peak_speed_m_s`` -- largest |z velocity| [m/s];
* ``held`` -- the object came to rest (a steady state exists) within the horizon.
"""

from __future__ import annotations

import csv
import functools
import io
import itertools
import math
from pathlib import Path

import numpy as np

from huminitive_env.atomic import write_text_atomic
from huminitive_env.bondgraph.grasp import GraspModel, simulate_grasp
from huminitive_env.bondgraph.metrics import grasp_metrics
from huminitive_env.bondgraph.table5 import grasp_params_for
from huminitive_env.jobs import Backend, job_key, run_jobs
from huminitive_env.params import GraspParams

__all__ = ["parse_grid", "run_sweep", "sweep_point", "write_sweep_csv", "SWEEP_FIELDS"]

SWEEP_FIELDS = (
    "ks_n_per_m", "rd_ns_per_m", "rf_ns_per_m",
    "max_slip_m", "peak_drop_m", "steady_drop_m", "settling_time_s", "peak_speed_m_s",
    "held", "energy_relative_residual", "t_end_s",
)


def parse_grid(text: str, name: str, allow_zero: bool = False) -> tuple[float, ...]:
    """Parse ``"10,15,20"`` or ``"start:stop:count"`` into sorted unique values.

    Raises ``ValueError`` for an empty grid, non-numbers, non-finite, negative values, or
    zero when ``allow_zero`` is false.
    """
    text = (text or "").strip()
    if not text:
        raise ValueError(f"{name} grid is empty")
    form = f"{name} grid {text!r}: expected 'a,b,c' or 'start:stop:count'"
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(form)
        try:
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise ValueError(form) from None
        if count < 1:
            raise ValueError(f"{name} grid {text!r}: count must be >= 1, got {count}")
        values = np.linspace(start, stop, count).tolist()
    else:
        try:
            values = [float(p) for p in text.split(",") if p.strip()]
        except ValueError:
            raise ValueError(form) from None
    if not values:
        raise ValueError(f"{name} grid is empty")
    for v in values:
        if not math.isfinite(v):
            raise ValueError(f"{name} grid {text!r}: values must be finite, got {v}")
        if v < 0 or (v == 0 and not allow_zero):
            raise ValueError(f"{name} grid {text!r}: values must be {'>= 0' if allow_zero else '> 0'}, got {v:g}")
    return tuple(sorted(set(values)))


def sweep_point(model: GraspModel, base: GraspParams | None, t_end: float | None, job: dict) -> dict:
    """One grid point ``job = {"ks_n_per_m", "rd_ns_per_m", "rf_ns_per_m", ...}``: its record (SI units)."""
    k, d, f = job["ks_n_per_m"], job["rd_ns_per_m"], job["rf_ns_per_m"]
    run = simulate_grasp(grasp_params_for(k, d, f, base), model, t_end=t_end)
    m = grasp_metrics(run)
    z = m.axes["z"]
    drop = -run.displacement[:, 2]
    return {
        "ks_n_per_m": k, "rd_ns_per_m": d, "rf_ns_per_m": f,
        "max_slip_m": m.max_slip_m,
        "peak_drop_m": float(np.max(drop)),
        "steady_drop_m": float(drop[-1]) if z.at_rest else float("nan"),
        "settling_time_s": z.settling_time_s,
        "peak_speed_m_s": abs(z.peak_velocity_m_s),
        "held": z.at_rest,
        "energy_relative_residual": m.energy_relative_residual,
        "t_end_s": float(run.t[-1]),
    }


def run_sweep(ks: tuple[float, ...], rd: tuple[float, ...], rf: tuple[float, ...],
              model: GraspModel = GraspModel(), base: GraspParams | None = None,
              t_end: float | None = None, backend: Backend | None = None,
              jobs_dir: str | Path | None = None, progress: bool = False) -> list[dict]:
    """Simulate every (Ks, Rd, Rf) combination; one record (SI units) per point, in grid order.

    Each point is a job of :func:`huminitive_env.jobs.run_jobs` on ``backend`` (default serial); with
    ``jobs_dir`` the records are kept there as they finish and a rerun skips the points found."""
    if not (ks and rd and rf):
        raise ValueError("sweep grids must not be empty")
    # the model and base parameters ride with the job function; their repr in the job keys the jobs_dir cache
    setup = {"model": repr(model), "base": repr(base), "t_end_s": t_end}
    jobs = [{"key": job_key(f"ks{k!r}", f"rd{d!r}", f"rf{f!r}"), "ks_n_per_m": k, "rd_ns_per_m": d,
             "rf_ns_per_m": f, **setup} for k, d, f in itertools.product(ks, rd, rf)]
    return run_jobs(functools.partial(sweep_point, model, base, t_end), jobs, backend=backend, out_dir=jobs_dir,
                    progress=progress, desc="grasp sweep")


def write_sweep_csv(records: list[dict], path: str | Path) -> Path:
    """Write the sweep records as CSV (atomically); NaN is written as an empty cell."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=SWEEP_FIELDS, lineterminator="\n")
    w.writeheader()
    for r in records:
        w.writerow({k: ("" if isinstance(r[k], float) and not math.isfinite(r[k]) else
                        (f"{r[k]:.9g}" if isinstance(r[k], float) else r[k])) for k in SWEEP_FIELDS})
    return write_text_atomic(path, buf.getvalue())
