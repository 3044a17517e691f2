"""Generated grasp data: the excitation, data-collection PID and sensors of the grasp rig.

:func:`~huminitive_env.identify.makedata.make_data` on a grasp model (finger pads + an object
slide joint, e.g. ``builtin:huminitive_grasp_rig``) uses, unless told otherwise:

* :class:`GraspExcitation` -- the pads' setpoints are compressions ``x_ref = F / Ks`` of a
  grip-force schedule: 1 s segments at random levels of 0.3..3 x ``GraspParams.grip_force_n``
  (per pad within +-15 % of the segment's level), one segment in five released (0 N), joined
  by 0.2 s cosine ramps (the squeezing/releasing phases); so the normal forces ``N_i`` take many
  values and the power law's exponent is identifiable. On top, a grip dither of
  +-1 x ``grip_force_n`` (5 Hz, random phase per pad) keeps the pads moving faster than the
  residual's stiction speed (0.02 m/s) most of the time: their ``Rd`` needs compression rates,
  and a pad at rest would let a dry-friction candidate (coulomb, stribeck) absorb the force
  ripple through the residual's stiction clamp (a false positive). The dither lifts the pads
  off (``N = 0``) for part of each cycle in the light and released segments.
  The object follows a reciprocating
  lift stroke (two harmonics of 0.4 Hz, +-4 cm, random phase), so it slides both ways and
  sticks at every reversal until the pull overcomes the friction (a reciprocating tribometer).
* :func:`grasp_collection_pid` -- per joint ``P = m w^2`` (``w = 2 pi 16 Hz``, ``m`` the joint's
  inertia), ``I = 10 P / s``, ``D`` the damping still missing for a damping ratio of 0.7 given
  the joint's own damping and stiffness (0 on the rig: ``Rd`` and ``sum Rf`` already damp it),
  ``N = 100 1/s``. The arm's 4 Hz design (:func:`~huminitive_env.identify.makedata.collection_pid`)
  would be far softer than the 200 N/m pads and could not pull the object through its friction.
* :data:`GRASP_NOISE` -- linear encoders of 1 um resolution (``counts_per_rev`` counts per
  ``2 pi`` m), 1 um white position noise, 0.005 N white force ripple on every drive.
"""

from __future__ import annotations

import math

import numpy as np

from huminitive_env.identify.grasp_rig import is_grasp_model, pad_joints, slide_joints
from huminitive_env.identify.makedata import Noise
from huminitive_env.params import GraspParams, PIDGains

__all__ = ["GraspExcitation", "grasp_collection_pid", "grasp_collection", "GRASP_NOISE", "LINEAR_RESOLUTION_M"]

LINEAR_RESOLUTION_M = 1e-6
"""Linear encoder resolution of the rig's generated data [m]."""
GRASP_SAMPLE_RATE_HZ = 500.0
"""Sample rate of generated grasp data [Hz] (the rig simulates ten physics steps per sample)."""
GRASP_NOISE = Noise(counts_per_rev=int(round(2 * math.pi / LINEAR_RESOLUTION_M)), position_noise_rad=1e-6,
                    torque_noise_nm=0.005)
"""Sensing of generated grasp data (for slide joints the fields are in m and N)."""


class GraspExcitation:
    """Grip-force schedule on the pads and a reciprocating stroke on the object (see module docstring)."""

    segment_s = 1.0
    ramp_s = 0.2
    level_range = (0.3, 3.0)
    release_probability = 0.2
    pad_spread = 0.15
    stroke_m = 0.04
    stroke_hz = 0.4
    fade_s = 1.0
    dither_frac = 1.0
    dither_hz = 5.0

    def __init__(self, model, seed: int, amplitude: float = 0.5, duration_s: float = 30.0, check=None):
        ctx = model.ctx
        if not is_grasp_model(ctx):
            raise ValueError(f"{ctx.name} is not a grasp model (finger pads + an object slide joint)")
        rng = np.random.default_rng([seed, 7])
        self.joints = ctx.joints
        self.home = ctx.home.copy()
        self.pads = ctx.joint_index(pad_joints(ctx))
        self.objs = ctx.joint_index(slide_joints(ctx))
        m = ctx.model
        self.ks = m.jnt_stiffness[ctx.jids[self.pads]].astype(float)
        self.grip_n = GraspParams().grip_force_n
        self.stroke = self.stroke_m * float(amplitude) / 0.5  # the default amplitude (0.5) is the 4 cm stroke
        n_seg = int(math.ceil(duration_s / self.segment_s)) + 2
        lv = rng.uniform(*self.level_range, size=n_seg) * self.grip_n
        lv[rng.random(n_seg) < self.release_probability] = 0.0
        lv[0] = 0.0  # the log starts open
        spread = rng.uniform(1 - self.pad_spread, 1 + self.pad_spread, size=(n_seg, len(self.pads)))
        self.levels_n = lv[:, None] * spread
        self.phase = rng.uniform(0, 2 * math.pi, size=len(self.objs))
        self.dither_phase = rng.uniform(0, 2 * math.pi, size=len(self.pads))

    def grip_force(self, t) -> np.ndarray:
        """Scheduled pad force [N] at times ``t``, ``(n, n_pads)``."""
        t = np.atleast_1d(np.asarray(t, float))
        k = np.clip(np.floor(t / self.segment_s).astype(int), 0, len(self.levels_n) - 1)
        prev = self.levels_n[np.maximum(k - 1, 0)]
        cur = self.levels_n[k]
        s = np.clip((t - k * self.segment_s) / self.ramp_s, 0, 1)[:, None]
        w = 0.5 - 0.5 * np.cos(math.pi * s)
        return prev + w * (cur - prev)

    def __call__(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, float))
        out = np.tile(self.home, (len(t), 1))
        s = np.clip(t / self.fade_s, 0, 1)
        fade = (s * s * (3 - 2 * s))[:, None]
        th = 2 * math.pi * t[:, None]
        dither = np.sin(self.dither_hz * th + self.dither_phase)
        out[:, self.pads] = (self.grip_force(t) + fade * self.dither_frac * self.grip_n * dither) / self.ks
        ph = 2 * math.pi * self.stroke_hz * t[:, None]
        stroke = (np.sin(ph) + 0.3 * np.sin(2 * ph + self.phase)) / 1.2
        out[:, self.objs] = self.home[self.objs] + fade * self.stroke * stroke
        return out

    def describe(self) -> dict:
        return {"type": "grasp", "segment_s": self.segment_s, "ramp_s": self.ramp_s,
                "grip_levels_n": self.levels_n.tolist(), "stroke_m": self.stroke, "stroke_hz": self.stroke_hz,
                "stroke_phase_rad": self.phase.tolist(), "fade_s": self.fade_s,
                "dither_n": self.dither_frac * self.grip_n, "dither_hz": self.dither_hz}


def grasp_collection_pid(model, freq_hz: float = 16.0, zeta: float = 0.7) -> list[PIDGains]:
    """Data-collection PID of a grasp rig (see the module docstring)."""
    ctx = model.ctx
    m = ctx.model
    w = 2 * math.pi * freq_hz
    out = []
    for j, jid, dof in zip(ctx.joints, ctx.jids, ctx.dofs):
        mass = ctx.inertia_diag[j]
        k = float(m.jnt_stiffness[jid])
        c = float(m.dof_damping[dof])
        p = mass * w * w
        d = max(0.0, 2 * zeta * math.sqrt((k + p) * mass) - c)
        out.append(PIDGains(p=p, i=10.0 * p, d=d, n=100.0, integrator_limit_nm=20.0))
    return out


def grasp_collection(model):
    """``(excitation, pid_gains, noise, sample_rate_hz)`` for a grasp model; all ``None`` for any other."""
    if not is_grasp_model(model.ctx):
        return None, None, None, None
    return GraspExcitation, grasp_collection_pid(model), GRASP_NOISE, GRASP_SAMPLE_RATE_HZ
