"""Independent data path for the generalization benchmark of ``huminitive_env.identify.diagnose``.

Nothing here comes from the toolkit: no stepping, effect, controller or noise code of
``huminitive_env.identify`` (``sim``, ``makedata``, ``effects``), ``huminitive_env.friction`` or
``huminitive_env.pid`` is imported or copied. Every hidden effect is written again from its
physics, on a plain MuJoCo loop (``mujoco.mj_step`` on a model compiled from the robot MJCF, edited
with ``mujoco.MjSpec`` / the compiled ``MjModel`` for the structural effects). The files are written
in the toolkit's measurement format (version 1, ``docs/identify.md`` section 2) by this module's own
writer; the truth goes into ``<stem>.answer.json``, which the toolkit never reads.

Physics of each effect (per joint j, qd the link velocity, q the link angle, h the physics step):

* ``coulomb``      dry friction F_c: "exact" = MuJoCo ``dof_frictionloss`` (constraint, true stiction),
                   or "smooth" = ``-F_c tanh(qd / v_s)``, v_s in 0.01..0.05 rad/s.
* ``viscous``      ``-f qd`` (``dof_damping``).
* ``stribeck``     ``-(F_s - F_c) exp(-c |qd|) sign(qd)`` on top of a small Coulomb part F_c (exact:
                   the friction-loss bound F_c + (F_s - F_c) exp(-c |qd|) updated every step).
* ``payload``      an extra body (point-like sphere) on the last link, COM offset from its frame.
* ``link_mass``    one link's mass and rotational inertia scaled by (1 + e), COM kept.
* ``armature``     reflected rotor inertia (``dof_armature``).
* ``lag``          applied torque = first-order lag of the held command, exact ZOH discretisation
                   ``y+ = a y + (1 - a) u``, ``a = exp(-h / T)``; the physics sees the exact mean over the step.
* ``delay``        ring buffer of round(d / h) physics steps (same delay on every joint).
* ``saturation``   ``clip(u, -L, L)`` with L a quantile of the undisturbed command (5..25 % above it).
* ``sensor_offset`` the encoder reads q + o (the controller sees it too).
* ``elasticity``   rotor J_m driven by the motor torque, spring k (+ small damper) to the link; rotor
                   integrated here (semi-implicit Euler at h), coupling torque to the link through
                   ``qfrc_applied``; encoder on the motor side.
* ``backlash``     same rotor behind a gap +-b: no coupling inside, stiff one-sided spring + damper outside.
* ``load_friction`` dry friction mu_r |F_joint|, F_joint the linear force the joint transmits, from
                   ``mj_rnePostConstraint`` (``cfrc_int`` of the joint's body, 3 linear components) of the
                   previous physics step.
* ``torque_bias`` / ``torque_gain``  applied = k u + b.
* outside the library: ``cogging`` (A sin(k q + phi), k = 4..12 periods per turn), ``friction_drift``
  (Coulomb falling 40..60 % over the log, warm-up), ``asymmetric_friction`` (F+ != F-).

Smooth dry friction is stiff near qd = 0; it is applied as ``f(qd) + s qd`` through ``qfrc_applied``
plus ``s`` in ``dof_damping`` (``s`` = local slope of the law), so MuJoCo's implicit damping integrates
the stiff part (a linearly implicit step; the applied law is ``f`` up to O(h)).

Logging: physics step 0.5..1 ms, controller and log at 100..1000 Hz (every k-th physics step, the
command held in between), encoder quantised to 2^12..2^20 counts per turn, Gaussian noise on the
logged torque (0.2..2 % of the joint's RMS torque), PID (or PD + nominal gravity feed-forward)
with gains from the nominal mass matrix at home (3..8 Hz bandwidth), excitation a 5-harmonic
Fourier series, point-to-point quintic moves with pauses, or a chirp.

Repeat runs of one robot (``run`` > 0 in :func:`draw_case` / :func:`generate`; "same robot, same day,
same protocol"). Shared with run 0 of the same (robot, case, seed): the robot, the hidden effects and all
their parameters (for saturation the joints and limits run 0's pilot chose), the logging conditions
(physics step, sample rate, encoder counts, torque-noise fraction of the RMS torque, torque source,
friction mode), the controller (its kind, bandwidth and gains: those of run 0's last attempt, including a
lowered bandwidth or switched feed-forward after a rejected run-0 attempt), the excitation kind, its
speed and per-joint amplitude bound (times 0.85^k after k rejected run-0 attempts). Redrawn from an
independent stream ``default_rng(_seed_for(seed, robot, case) + [run])``: the excitation's realisation
(Fourier coefficients and base frequency, point-to-point moves, chirp band, phases and signs; then scaled,
like run 0's, until the nominal torque stays within 70 % of the limits) and the torque noise samples (with
run 0's noise std in N m: the same sensor).
A repeat run is simulated once with run 0's gains (no retries: if the protocol fails on it, the run is
marked unusable); what it takes from run 0's simulation is recomputed from the seed (one extra simulation
of run 0 per process, cached), never read from a caller's case dict. Run 0 is exactly the single-run case (the same files, bit for bit); repeat files carry
``__r{run}`` in their names and ``answer.json`` a ``run`` field.
"""

from __future__ import annotations

import copy
import functools
import json
import math
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
ROBOT_DIR = HERE / "robots"
TWO_PI = 2.0 * math.pi
G = 9.81

__all__ = ["Robot", "ROBOTS", "LIBRARY_CASES", "OUTSIDE_CASES", "PAIR_CASES", "ALL_CASES", "ACTUATOR_EFFECTS",
           "ExactLag", "RingDelay", "quantize", "Rig", "draw_case", "simulate", "generate", "write_measurement"]


# ----------------------------------------------------------------------------- robots
@dataclass(frozen=True)
class Robot:
    name: str
    path: Path
    joints: tuple
    pitch: tuple            # joints in a vertical plane (gravity-loaded)
    builtin: bool = False   # the toolkit's own built-in model (Model(None) / "builtin:huminitive_arm")

    @property
    def model_mjcf(self) -> str | None:
        """What to hand to ``huminitive_env.identify.Model`` as ``mjcf``."""
        return None if self.builtin else str(self.path)


ROBOTS = {
    "huminitive_arm": Robot("huminitive_arm", REPO / "assets" / "huminitive_arm" / "scene.xml",
                            ("yaw", "shoulder", "elbow", "wrist"), ("shoulder", "elbow", "wrist"), builtin=True),
    "pendulum1": Robot("pendulum1", ROBOT_DIR / "pendulum1.xml", ("pivot",), ("pivot",)),
    "double_pendulum": Robot("double_pendulum", ROBOT_DIR / "double_pendulum.xml", ("shoulder", "elbow"),
                             ("shoulder", "elbow")),
    "ypp3": Robot("ypp3", ROBOT_DIR / "ypp3.xml", ("yaw", "shoulder", "elbow"), ("shoulder", "elbow")),
    "ur5e": Robot("ur5e", ROBOT_DIR / "ur5e.xml",
                  ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"),
                  ("shoulder_lift", "elbow", "wrist_1")),
}

LIBRARY_CASES = ("coulomb", "viscous", "stribeck", "payload", "link_mass", "armature", "lag", "delay", "saturation",
                 "sensor_offset", "elasticity", "backlash", "load_friction", "torque_bias", "torque_gain")
"""Effects with a counterpart in the toolkit's library (torque_bias / torque_gain only if EFFECTS has them)."""
OUTSIDE_CASES = ("cogging", "friction_drift", "asymmetric_friction")
PAIR_CASES = ("coulomb+lag", "coulomb+payload", "viscous+sensor_offset", "armature+coulomb", "lag+payload")
ALL_CASES = LIBRARY_CASES + OUTSIDE_CASES + PAIR_CASES + ("clean",)
ACTUATOR_EFFECTS = {"lag", "delay", "saturation", "torque_bias", "torque_gain"}
"""Effects between the command and the joint: these cases always log the command (a measured torque would hide them)."""
FRICTION_EFFECTS = {"coulomb", "stribeck", "load_friction", "friction_drift", "asymmetric_friction"}


# ----------------------------------------------------------------------------- building blocks
class ExactLag:
    """First-order lag ``T y' + y = u`` of a piecewise-constant input, discretised exactly.

    ``step(u)`` advances one step of length ``h`` with ``u`` held: the state becomes
    ``a y + (1 - a) u`` (``a = exp(-h / T)``, the exact solution at the step's end) and the return
    value is the exact mean of ``y`` over the step (what the physics integrates).
    """

    def __init__(self, time_constant_s: np.ndarray, h: float, y0: np.ndarray):
        self.T = np.asarray(time_constant_s, float)
        self.h = float(h)
        self.a = np.exp(-self.h / self.T)
        self.mean_gain = self.T / self.h * (1.0 - self.a)   # int_0^h exp(-t/T) dt / h
        self.y = np.array(y0, float)

    def step(self, u: np.ndarray) -> np.ndarray:
        y0 = self.y
        mean = u + (y0 - u) * self.mean_gain
        self.y = self.a * y0 + (1.0 - self.a) * u
        return mean


class RingDelay:
    """Delay of exactly ``n`` calls: ``push(u)`` returns the value pushed ``n`` calls earlier (the
    buffer starts filled with ``u0``, the drive was holding before the log started)."""

    def __init__(self, n: int, u0: np.ndarray):
        self.n = int(n)
        self.buf = np.tile(np.asarray(u0, float), (max(self.n, 1), 1))
        self.k = 0

    def push(self, u: np.ndarray) -> np.ndarray:
        if self.n == 0:
            return np.array(u, float)
        out = self.buf[self.k].copy()
        self.buf[self.k] = u
        self.k = (self.k + 1) % self.n
        return out


def quantize(q: np.ndarray, counts_per_turn: int) -> np.ndarray:
    """An incremental encoder's reading: the angle rounded to the nearest count (2 pi / counts)."""
    step = TWO_PI / counts_per_turn
    return np.round(np.asarray(q, float) / step) * step


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x ** 3 * (10.0 - 15.0 * x + 6.0 * x * x)


def _seed_for(seed: int, robot: str, case: str) -> list[int]:
    return [int(seed), zlib.crc32(robot.encode()), zlib.crc32(case.encode())]


def _compile(robot: Robot, payload: dict | None = None) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(robot.path))
    if payload is not None:
        body = spec.body(payload["body"])
        pb = body.add_body(name="hidden_payload", pos=list(payload["pos_m"]))
        pb.add_geom(name="hidden_payload", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[payload["radius_m"], 0, 0],
                    mass=payload["mass_kg"], contype=0, conaffinity=0)
    m = spec.compile()
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    return m


def _ids(m: mujoco.MjModel, joints: Sequence[str]):
    jid = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints])
    if (jid < 0).any():
        raise ValueError(f"joint missing in model: {joints}")
    return jid, m.jnt_dofadr[jid].copy(), m.jnt_qposadr[jid].copy(), m.jnt_bodyid[jid].copy()


def _home(m: mujoco.MjModel) -> np.ndarray:
    kid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
    return m.key_qpos[kid].copy() if kid >= 0 else m.qpos0.copy()


def _deepest_body(m, bodies) -> int:
    def depth(b):
        n = 0
        while b > 0:
            b = int(m.body_parentid[b])
            n += 1
        return n
    return int(max(bodies, key=depth))


# ----------------------------------------------------------------------------- the plant
class Rig:
    """The robot with its hidden effects, stepped one physics step at a time.

    ``effects`` maps effect names to parameter dicts (per-joint arrays in the robot's joint order);
    see :func:`draw_case`. ``u0`` is the command the drive held before the start (primes lag / delay).
    """

    def __init__(self, robot: Robot, effects: dict, h: float, q0: np.ndarray | None = None,
                 u0: np.ndarray | None = None, friction_mode: str = "exact", record: bool = False):
        self.robot = robot
        self.effects = effects
        self.h = float(h)
        self.mode = friction_mode
        self.m = m = _compile(robot, effects.get("payload"))
        m.opt.timestep = self.h
        self.d = d = mujoco.MjData(m)
        self.jid, self.dofs, self.qadr, self.bodies = _ids(m, robot.joints)
        nj = self.nj = len(robot.joints)
        # dry-friction constraint rows: stiff (creep < 1e-4 rad/s below the bound)
        m.dof_solref[:] = [0.004, 1.0]
        m.dof_solimp[:] = [0.999, 0.9999, 0.001, 0.5, 2.0]
        if "link_mass" in effects:
            e = effects["link_mass"]
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, e["body"])
            m.body_mass[b] *= 1.0 + e["frac"]
            m.body_inertia[b] *= 1.0 + e["frac"]
        if "armature" in effects:
            m.dof_armature[self.dofs] += effects["armature"]["inertia_kgm2"]
        self.visc = m.dof_damping[self.dofs].copy()
        if "viscous" in effects:
            self.visc += effects["viscous"]["coeff_nms_per_rad"]
        m.dof_damping[self.dofs] = self.visc
        self.fl0 = m.dof_frictionloss[self.dofs].copy()
        mujoco.mj_setConst(m, d)   # (uses d as scratch: set the state afterwards)
        mujoco.mj_resetData(m, d)
        d.qpos[:] = _home(m)[:m.nq]
        if q0 is not None:
            d.qpos[self.qadr] = q0
        mujoco.mj_forward(m, d)
        self.t = 0.0
        # ---- dry friction terms: exact (friction-loss bound) or smooth (tanh law)
        z = np.zeros(nj)
        self.fc = effects.get("coulomb", {}).get("torque_nm", z) + effects.get("stribeck", {}).get("coulomb_nm", z)
        self.stp = effects.get("stribeck", {}).get("peak_nm", z)
        self.stc = effects.get("stribeck", {}).get("decay_s_per_rad", z)
        self.mu = effects.get("load_friction", {}).get("mu_r_m", z)
        dr = effects.get("friction_drift")
        self.drift = dr
        asym = effects.get("asymmetric_friction")
        self.f_plus = asym["plus_nm"] if asym else z
        self.f_minus = asym["minus_nm"] if asym else z
        self.has_dry = bool(np.any(self.fc) or np.any(self.stp) or np.any(self.mu) or dr is not None
                            or asym is not None)
        self.vs = float(effects.get("_friction", {}).get("v_s", 0.02))
        self.smooth = self.mode == "smooth" or asym is not None
        self.F_joint = np.zeros(nj)
        if np.any(self.mu):
            mujoco.mj_rnePostConstraint(m, d)
            self.F_joint = np.linalg.norm(d.cfrc_int[self.bodies, 3:6], axis=1)
        cog = effects.get("cogging")
        self.cog = cog
        # ---- actuator chain
        u0 = np.zeros(nj) if u0 is None else np.asarray(u0, float)
        dl = effects.get("delay")
        self.delay = RingDelay(dl["steps"], u0) if dl else None
        lg = effects.get("lag")
        self.lag = ExactLag(lg["time_constant_s"], self.h, u0) if lg else None
        self.sat = effects["saturation"]["limit_nm"] if "saturation" in effects else None
        self.gain = effects["torque_gain"]["gain"] if "torque_gain" in effects else None
        self.bias = effects["torque_bias"]["bias_nm"] if "torque_bias" in effects else None
        self.offset = effects["sensor_offset"]["offset_rad"] if "sensor_offset" in effects else None
        # ---- rotors (elasticity / backlash): motor-side state per joint (masked)
        el, bl = effects.get("elasticity"), effects.get("backlash")
        self.rotor = None
        if el or bl:
            r = el or bl
            self.rotor = {"kind": "elastic" if el else "backlash", "mask": r["mask"].astype(bool),
                          "J": r["rotor_inertia_kgm2"], "k": r["stiffness_nm_per_rad"], "c": r["damping_nms_per_rad"],
                          "b": r.get("half_gap_rad", z), "th": d.qpos[self.qadr].copy(), "w": np.zeros(nj)}
        self.record = record
        self.log_u, self.log_applied = [], []
        self.applied = np.zeros(nj)

    # -- state -------------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        return self.d.qpos[self.qadr].copy()

    @property
    def qd(self) -> np.ndarray:
        return self.d.qvel[self.dofs].copy()

    def set_rotor_hold(self, tau_hold: np.ndarray) -> None:
        """Pre-load the transmission so that it transmits ``tau_hold`` at rest (start of the log)."""
        r = self.rotor
        if r is None:
            return
        q = self.q
        if r["kind"] == "elastic":
            th = q + tau_hold / r["k"]
        else:
            th = q + np.sign(tau_hold) * (r["b"] + np.abs(tau_hold) / r["k"])
        r["th"] = np.where(r["mask"], th, q)
        r["w"][:] = 0.0

    def encoder_true(self) -> np.ndarray:
        """The unquantised encoder angle: motor side where a transmission is, plus the sensor offset."""
        q = self.q
        if self.rotor is not None:
            q = np.where(self.rotor["mask"], self.rotor["th"], q)
        if self.offset is not None:
            q = q + self.offset
        return q

    def holding_torque(self) -> np.ndarray:
        """The torque the joints need to hold the current pose at rest (true model: gravity)."""
        d = self.d
        qv = d.qvel.copy()
        d.qvel[:] = 0
        mujoco.mj_forward(self.m, d)
        tau = d.qfrc_bias[self.dofs].copy()
        d.qvel[:] = qv
        mujoco.mj_forward(self.m, d)
        return tau

    def command_for_torque(self, tau: np.ndarray) -> np.ndarray:
        """The command that makes the actuator chain deliver ``tau`` in steady state (gain / bias)."""
        u = np.array(tau, float)
        if self.bias is not None:
            u = u - self.bias
        if self.gain is not None:
            u = u / self.gain
        return u

    # -- one physics step ---------------------------------------------------------
    def actuator(self, u: np.ndarray) -> np.ndarray:
        """Command -> motor torque (delay, lag, saturation, gain, bias in that order)."""
        y = u
        if self.delay is not None:
            y = self.delay.push(y)
        if self.lag is not None:
            y = self.lag.step(y)
        if self.sat is not None:
            y = np.clip(y, -self.sat, self.sat)
        if self.gain is not None:
            y = self.gain * y
        if self.bias is not None:
            y = y + self.bias
        return y

    def step(self, u: np.ndarray) -> None:
        m, d, dofs = self.m, self.d, self.dofs
        tau_m = self.actuator(np.asarray(u, float))
        self.applied = tau_m
        q, v = d.qpos[self.qadr], d.qvel[dofs]
        tau = tau_m
        r = self.rotor
        if r is not None:
            dth = r["th"] - q
            dw = r["w"] - v
            if r["kind"] == "elastic":
                tc = r["k"] * dth + r["c"] * dw
            else:
                b = r["b"]
                pen = np.where(dth > b, dth - b, np.where(dth < -b, dth + b, 0.0))
                tc = r["k"] * pen + r["c"] * dw * (pen != 0)
                tc = np.where(pen > 0, np.maximum(tc, 0.0), np.where(pen < 0, np.minimum(tc, 0.0), 0.0))
            tc = np.where(r["mask"], tc, 0.0)
            tau = np.where(r["mask"], tc, tau_m)
        extra = np.zeros(self.nj)
        damp = self.visc
        if self.has_dry:
            Fc = self.fc.copy()
            if self.drift is not None:
                dr = self.drift
                Fc = Fc + dr["start_nm"] * (1.0 - dr["fall"] * (1.0 - math.exp(-self.t / dr["tau_s"]))
                                            / (1.0 - math.exp(-dr["duration_s"] / dr["tau_s"])))
            F = Fc + self.stp * np.exp(-self.stc * np.abs(v)) + self.mu * self.F_joint
            if self.smooth:
                th_ = np.tanh(v / self.vs)
                sech2 = 1.0 - th_ * th_
                fmean = 0.5 * (self.f_plus + self.f_minus)
                fdiff = 0.5 * (self.f_plus - self.f_minus)
                f = -(F + fmean) * th_ - fdiff * np.abs(th_)
                slope = np.maximum((F + fmean + fdiff * np.sign(v)) * sech2 / self.vs, 0.0)
                extra = extra + f + slope * v
                damp = self.visc + slope
            else:
                m.dof_frictionloss[dofs] = self.fl0 + F
        if self.cog is not None:
            c = self.cog
            extra = extra + c["amplitude_nm"] * np.sin(c["periods_per_turn"] * q + c["phase_rad"])
        if self.smooth and self.has_dry:
            m.dof_damping[dofs] = damp
        d.qfrc_applied[dofs] = tau + extra
        if self.record:
            self.log_u.append(np.array(u, float))
            self.log_applied.append(tau_m.copy())
        mujoco.mj_step(m, d)
        if np.any(self.mu):
            mujoco.mj_rnePostConstraint(m, d)   # forces of the state just stepped from
            self.F_joint = np.linalg.norm(d.cfrc_int[self.bodies, 3:6], axis=1)
        if r is not None:
            w = r["w"] + self.h * (tau_m - tc) / np.where(r["mask"], r["J"], 1.0)
            r["w"] = np.where(r["mask"], w, 0.0)
            r["th"] = np.where(r["mask"], r["th"] + self.h * r["w"], d.qpos[self.qadr])
        self.t += self.h


# ----------------------------------------------------------------------------- controller
class DriveController:
    """PID (optionally plus a feed-forward torque) at the log rate; output clipped at the torque limit.

    Derivative on the measured velocity (backward difference of the encoder, first-order low-pass);
    the integral is clamped (conditional integration while the output saturates).
    """

    def __init__(self, kp, ki, kd, dt, limit, v_cut_hz, i0, q0, gravity=None, i_limit=None):
        self.kp, self.ki, self.kd = np.asarray(kp), np.asarray(ki), np.asarray(kd)
        self.dt, self.limit = dt, np.asarray(limit)
        self.i_limit = self.limit if i_limit is None else np.minimum(np.asarray(i_limit), self.limit)
        self.beta = math.exp(-TWO_PI * v_cut_hz * dt)
        self.I = np.array(i0, float)
        self.q_prev = np.array(q0, float)
        self.v = np.zeros_like(self.q_prev)
        self.gravity = gravity

    def __call__(self, q_enc, q_ref, qd_ref, ff=0.0):
        self.v = self.beta * self.v + (1.0 - self.beta) * (q_enc - self.q_prev) / self.dt
        self.q_prev = q_enc
        e = q_ref - q_enc
        u = self.kp * e + self.kd * (qd_ref - self.v) + self.I + ff
        if self.gravity is not None:
            u = u + self.gravity(q_enc)
        out = np.clip(u, -self.limit, self.limit)
        free = (out == u) | (np.sign(e) != np.sign(u))
        self.I = np.clip(self.I + np.where(free, self.ki * e * self.dt, 0.0), -self.i_limit, self.i_limit)
        return out


class NominalModel:
    """The robot's nominal MJCF (no hidden effect): mass matrix, gravity, inverse dynamics."""

    def __init__(self, robot: Robot):
        self.m = _compile(robot)
        self.d = mujoco.MjData(self.m)
        self.jid, self.dofs, self.qadr, self.bodies = _ids(self.m, robot.joints)
        self.home_full = _home(self.m)[:self.m.nq]
        self.home = self.home_full[self.qadr].copy()
        self.limit = np.array([self.m.actuator_ctrlrange[self._act(j), 1] for j in self.jid])
        self.range = self.m.jnt_range[self.jid].copy()

    def _act(self, jid):
        for a in range(self.m.nu):
            if self.m.actuator_trnid[a, 0] == jid:
                return a
        raise ValueError("joint without actuator")

    def _set(self, q, qd=None, qdd=None):
        d = self.d
        d.qpos[:] = self.home_full
        d.qpos[self.qadr] = q
        d.qvel[:] = 0
        d.qacc[:] = 0
        if qd is not None:
            d.qvel[self.dofs] = qd
        if qdd is not None:
            d.qacc[self.dofs] = qdd

    def mass_matrix(self, q) -> np.ndarray:
        self._set(q)
        mujoco.mj_forward(self.m, self.d)
        M = np.zeros((self.m.nv, self.m.nv))
        mujoco.mj_fullM(self.m, self.d, M)
        return M[np.ix_(self.dofs, self.dofs)].copy()

    def mass_diag(self, q) -> np.ndarray:
        return np.diag(self.mass_matrix(q)).copy()

    def effective_inertia(self, q) -> np.ndarray:
        """1 / (M^-1)_jj: the inertia joint j feels with the other joints free (the fastest local mode)."""
        return 1.0 / np.diag(np.linalg.inv(self.mass_matrix(q)))

    def gravity(self, q) -> np.ndarray:
        self._set(q)
        mujoco.mj_forward(self.m, self.d)
        return self.d.qfrc_bias[self.dofs].copy()

    def inverse(self, q, qd, qdd) -> np.ndarray:
        out = np.empty_like(q)
        for k in range(len(q)):
            self._set(q[k], qd[k], qdd[k])
            mujoco.mj_inverse(self.m, self.d)
            out[k] = self.d.qfrc_inverse[self.dofs]
        return out

    def joint_force_at_home(self) -> np.ndarray:
        self._set(self.home)
        mujoco.mj_forward(self.m, self.d)
        mujoco.mj_rnePostConstraint(self.m, self.d)
        return np.linalg.norm(self.d.cfrc_int[self.bodies, 3:6], axis=1)

    def moving_mass(self) -> float:
        root = [b for b in range(1, self.m.nbody) if self.m.body_parentid[b] == 0 and
                any(self._under(bb, b) for bb in self.bodies)]
        return float(sum(self.m.body_subtreemass[b] for b in root))

    def _under(self, b, root):
        while b > 0:
            if b == root:
                return True
            b = int(self.m.body_parentid[b])
        return False


# ----------------------------------------------------------------------------- excitation
def excitation(kind: str, rng: np.random.Generator, t: np.ndarray, amp: np.ndarray,
               speed: float = 1.0) -> tuple[np.ndarray, dict]:
    """Deviation from the start pose, ``(n, nj)``, starting and (after a ramp) moving within +-amp;
    ``speed`` multiplies every frequency (divides every duration)."""
    nj = len(amp)
    T = float(t[-1])
    info: dict = {"kind": kind, "speed": speed}
    if kind == "fourier":
        f0 = rng.uniform(0.1, 0.2) * speed
        h = np.arange(1, 6)
        a = rng.normal(size=(5, nj)) / h[:, None]
        b = rng.normal(size=(5, nj)) / h[:, None]
        w = TWO_PI * f0 * h
        x = np.sin(np.outer(t, w)) @ a + (np.cos(np.outer(t, w)) - 1.0) @ b
        x *= _smoothstep(t / 1.0)[:, None]
        x *= amp / np.max(np.abs(x), axis=0)
        info.update(base_hz=f0, harmonics=5)
    elif kind == "chirp":
        f0, f1 = rng.uniform(0.1, 0.2) * speed, rng.uniform(0.6, 1.1) * speed
        phase = rng.uniform(0, TWO_PI, nj)
        sign = rng.choice([-1.0, 1.0], nj)
        ph = TWO_PI * (f0 * t + (f1 - f0) * t * t / (2 * T))
        x = sign * np.sin(ph[:, None] + phase) * _smoothstep(t / 1.0)[:, None]
        # keep the acceleration moderate at the high end: amplitude falls with frequency
        f = f0 + (f1 - f0) * t / T
        fc = 0.7 * speed
        x *= (1.0 / (1.0 + (f / fc) ** 2))[:, None] * amp * (1.0 + (f0 / fc) ** 2)
        info.update(f0_hz=f0, f1_hz=f1)
    elif kind == "p2p":
        x = np.zeros((len(t), nj))
        cur = np.zeros(nj)
        s = rng.uniform(0.3, 0.6)
        moves = 0
        while s < T:
            dur = rng.uniform(0.6, 1.8) / speed
            pause = rng.uniform(0.15, 0.8) / speed
            tgt = rng.uniform(-1, 1, nj) * amp
            sel = (t >= s) & (t < s + dur)
            x[sel] = cur + (tgt - cur) * _smoothstep((t[sel] - s) / dur)[:, None]
            x[t >= s + dur] = tgt
            cur = tgt
            s += dur + pause
            moves += 1
        info.update(moves=moves)
    else:
        raise ValueError(kind)
    return x, info


# ----------------------------------------------------------------------------- case drawing
def _u(rng, lo, hi, n=None):
    return rng.uniform(lo, hi, n)


def _subset(rng, names: Sequence[str], joints: Sequence[str], k_max: int = 2) -> np.ndarray:
    """A random non-empty subset (at most k_max) of ``names`` as a mask over ``joints``."""
    k = int(rng.integers(1, min(k_max, len(names)) + 1))
    pick = rng.choice(len(names), size=k, replace=False)
    chosen = {names[i] for i in pick}
    return np.array([j in chosen for j in joints], float)


def _within_limits(nom: NominalModel, t: np.ndarray, rate: float, dev: np.ndarray):
    """Scale ``dev`` (in place) by 0.8 until the nominal inverse-dynamics torque of the reference stays within
    70 % of the limits (at most 5 times); returns the reference's pose, velocity and that torque on a <= 100 Hz grid."""
    tc = t[:: max(1, int(rate // 100))]
    for _ in range(6):
        qr = nom.home + dev[:: max(1, int(rate // 100))]
        dtc = tc[1] - tc[0]
        qd = np.gradient(qr, dtc, axis=0)
        qdd = np.gradient(qd, dtc, axis=0)
        tau_id = nom.inverse(qr, qd, qdd)
        worst = float(np.max(np.max(np.abs(tau_id), axis=0) / nom.limit))
        if worst <= 0.7:
            break
        dev *= 0.8
    return qr, qd, tau_id


def draw_case(robot: Robot, case: str, seed: int, duration_s: float = 20.0, run: int = 0) -> dict:
    """Logging conditions, reference and hidden effects of one case (everything from the seed).

    ``run`` > 0: a repeat run of run 0's robot and effect (see the module docstring for what is shared and
    what is redrawn): run 0's case with the excitation's realisation drawn again from the stream
    ``default_rng(_seed_for(seed, robot, case) + [run])``, which also gives the run's torque noise
    (``case["rng"]``). What run 0's simulation decides (saturation joints and limits, the controller of its
    last attempt) is taken over in :func:`simulate`.
    """
    if run < 0:
        raise ValueError(f"run must be >= 0, got {run}")
    if run > 0:
        return _repeat_case(robot, case, seed, duration_s, int(run))
    rng = np.random.default_rng(_seed_for(seed, robot.name, case))
    nom = NominalModel(robot)
    nj = len(robot.joints)
    parts = case.split("+") if case != "clean" else []
    # ---- logging conditions
    rate = float(rng.choice([100, 200, 250, 500, 1000]))
    h_target = _u(rng, 5e-4, 1e-3)
    sub = max(1, int(round((1.0 / rate) / h_target)))
    h = 1.0 / rate / sub
    counts = int(2 ** int(rng.integers(12, 21)))
    noise_frac = float(_u(rng, 0.002, 0.02))
    bw = float(_u(rng, 3.0, 8.0))
    zeta = float(_u(rng, 0.7, 1.0))
    ctrl_kind = str(rng.choice(["pid", "pd_gravity", "pid_ff"], p=[0.35, 0.25, 0.4]))
    exc_kind = str(rng.choice(["fourier", "p2p", "chirp"]))
    src = "command" if (set(parts) & ACTUATOR_EFFECTS) else str(rng.choice(["command", "measured"], p=[0.7, 0.3]))
    fr_mode = str(rng.choice(["exact", "smooth"]))
    v_s = float(_u(rng, 0.01, 0.05))
    # ---- reference: deviation from home inside the ranges
    n = int(round(duration_s * rate)) + 1
    t = np.arange(n) / rate
    home = nom.home
    margin = np.minimum(home - nom.range[:, 0], nom.range[:, 1] - home)
    amp = np.minimum(_u(rng, 0.35, 0.8, nj), 0.7 * margin)
    # saturation: a faster excitation, so that inertia (not gravity alone) makes the peak commands
    dev, exc_info = excitation(exc_kind, rng, t, amp, speed=2.0 if "saturation" in parts else 1.0)
    qr, qd, tau_id = _within_limits(nom, t, rate, dev)
    gmax = np.max(np.abs(np.array([nom.gravity(x) for x in qr])), axis=0)
    scale = np.sqrt(np.mean(tau_id ** 2, axis=0))
    scale = np.maximum(scale, 1e-3 * nom.limit)
    qd_rms = np.maximum(np.sqrt(np.mean(qd ** 2, axis=0)), 1e-3)
    Mh = nom.mass_diag(home)
    Meff = nom.effective_inertia(home)
    # ---- controller gains (nominal mass matrix at home)
    bw_eff = min(bw, rate / 30.0)
    fx: dict = {}
    hidden: dict = {}
    mask_all = np.ones(nj)
    pitch_names = [j for j in robot.joints if j in robot.pitch]
    dt_log = 1.0 / rate
    for p in parts:
        if p == "coulomb":
            hidden["coulomb"] = {"torque_nm": _u(rng, 0.04, 0.12, nj) * scale}
        elif p == "viscous":
            hidden["viscous"] = {"coeff_nms_per_rad": _u(rng, 0.05, 0.15, nj) * scale / qd_rms}
        elif p == "stribeck":
            peak = _u(rng, 0.05, 0.12, nj) * scale
            hidden["stribeck"] = {"peak_nm": peak, "decay_s_per_rad": _u(rng, 3.0, 15.0, nj),
                                  "coulomb_nm": _u(rng, 0.0, 0.25, nj) * peak}
        elif p == "load_friction":
            F = np.maximum(nom.joint_force_at_home(), 1e-6)
            hidden["load_friction"] = {"mu_r_m": _u(rng, 0.04, 0.12, nj) * scale / F}
        elif p == "payload":
            last = _deepest_body(nom.m, nom.bodies)
            mass = float(_u(rng, 0.1, 0.3) * nom.moving_mass())
            dirn = rng.normal(size=3)
            dirn /= np.linalg.norm(dirn)
            off = dirn * _u(rng, 0.02, 0.08)
            site = mujoco.mj_name2id(nom.m, mujoco.mjtObj.mjOBJ_SITE, "ee")
            base = nom.m.site_pos[site].copy() if site >= 0 and nom.m.site_bodyid[site] == last else np.zeros(3)
            hidden["payload"] = {"mass_kg": mass, "body": nom.m.body(last).name, "pos_m": base + off,
                                 "radius_m": 0.03}
        elif p == "link_mass":
            j = str(rng.choice(pitch_names))
            k = robot.joints.index(j)
            frac = float(rng.choice([-1.0, 1.0]) * _u(rng, 0.2, 0.5))
            hidden["link_mass"] = {"joint": j, "body": nom.m.body(int(nom.bodies[k])).name, "frac": frac}
        elif p == "armature":
            hidden["armature"] = {"inertia_kgm2": _u(rng, 0.2, 0.6, nj) * Mh}
        elif p == "lag":
            T = float(_u(rng, max(3e-3, 0.5 * dt_log), 15e-3))
            hidden["lag"] = {"time_constant_s": np.full(nj, T)}
        elif p == "delay":
            dd = float(_u(rng, max(2e-3, 0.5 * dt_log), max(12e-3, 2.0 * dt_log)))
            steps = max(1, int(round(dd / h)))
            hidden["delay"] = {"steps": steps, "delay_s": steps * h}
        elif p == "saturation":
            # joints and limits are chosen after a pilot run (simulate): L above the largest gravity torque
            hidden["saturation"] = {"target_fraction": float(_u(rng, 0.03, 0.15)), "_gmax": gmax, "mask": np.zeros(nj),
                                    "limit_nm": np.full(nj, np.inf)}
        elif p == "sensor_offset":
            msk = _subset(rng, pitch_names, robot.joints)
            hidden["sensor_offset"] = {"offset_rad": msk * rng.choice([-1.0, 1.0], nj) * _u(rng, 0.02, 0.08, nj)}
        elif p in ("elasticity", "backlash"):
            msk = _subset(rng, pitch_names, robot.joints)
            hidden[p] = {"mask": msk, "_j_frac": _u(rng, 0.1, 0.5, nj), "_defl": _u(rng, 0.01, 0.04, nj),
                         "_zeta": _u(rng, 0.05, 0.15, nj) if p == "elasticity" else _u(rng, 0.2, 0.4, nj),
                         "half_gap_rad": _u(rng, 0.005, 0.02, nj) * msk * (p == "backlash")}
        elif p == "torque_bias":
            hidden["torque_bias"] = {"bias_nm": rng.choice([-1.0, 1.0], nj) * _u(rng, 0.04, 0.12, nj) * scale}
        elif p == "torque_gain":
            hidden["torque_gain"] = {"gain": 1.0 + rng.choice([-1.0, 1.0], nj) * _u(rng, 0.1, 0.3, nj)}
        elif p == "cogging":
            msk = _subset(rng, list(robot.joints), robot.joints)
            hidden["cogging"] = {"amplitude_nm": msk * _u(rng, 0.06, 0.15, nj) * scale,
                                 "periods_per_turn": rng.integers(4, 13, nj).astype(float),
                                 "phase_rad": _u(rng, 0, TWO_PI, nj), "mask": msk}
        elif p == "friction_drift":
            hidden["friction_drift"] = {"start_nm": _u(rng, 0.06, 0.15, nj) * scale, "fall": float(_u(rng, 0.4, 0.6)),
                                        "tau_s": float(_u(rng, 0.3, 1.0) * duration_s), "duration_s": float(t[-1])}
        elif p == "asymmetric_friction":
            f0 = _u(rng, 0.05, 0.12, nj) * scale
            a = _u(rng, 0.4, 0.8, nj) * rng.choice([-1.0, 1.0], nj)
            hidden["asymmetric_friction"] = {"plus_nm": f0 * (1 + a), "minus_nm": f0 * (1 - a)}
        else:
            raise ValueError(f"unknown effect {p!r} in case {case!r}")
    # loop bandwidth: keep the phase of lag / delay small, stay below the transmission resonance
    lagish = hidden.get("lag", {}).get("time_constant_s", np.zeros(1))[0] + hidden.get("delay", {}).get("delay_s", 0.0)
    if lagish > 0:
        bw_eff = min(bw_eff, 0.35 / (TWO_PI * (lagish + dt_log)))
    w = TWO_PI * bw_eff
    kd = 2.0 * zeta * Meff * w   # (estimate for the rotor sizing; the gains are set in _run on the true plant)
    ki_ratio = float(_u(rng, 4.0, 10.0))
    for p in ("elasticity", "backlash"):
        if p in hidden:
            e = hidden[p]
            J = np.maximum(e.pop("_j_frac") * Mh, 1.0 * kd * dt_log)   # (motor-side loop: kd dt / J <= 1)
            defl = e.pop("_defl")
            k = scale / defl if p == "elasticity" else scale / (0.1 * e["half_gap_rad"] + 1e-12)
            Jeff = J * Mh / (J + Mh)
            k_max = (0.3 / h) ** 2 * Jeff
            k = np.minimum(k, k_max)
            zt = e.pop("_zeta")
            e.update(rotor_inertia_kgm2=J * e["mask"], stiffness_nm_per_rad=k, damping_nms_per_rad=2 * zt * np.sqrt(k * Jeff))
            if p == "elasticity":
                e["compliance_rad_per_nm"] = e["mask"] / k
                ws = float(np.min(np.sqrt(k / Jeff)[e["mask"] > 0]))
                bw_eff = min(bw_eff, ws / (3.0 * TWO_PI))   # loop well below the transmission resonance
    if bw_eff < 3.0:   # a slow loop cannot track without feed-forward
        ctrl_kind = "pid_ff"
    fx["_friction"] = {"v_s": v_s}
    cond = {"physics_dt_s": h, "substeps": sub, "sample_rate_hz": rate, "counts_per_turn": counts,
            "torque_noise_frac_of_rms": noise_frac, "controller": ctrl_kind, "bandwidth_hz": bw_eff,
            "bandwidth_drawn_hz": bw, "damping_ratio": zeta, "integral_ratio": ki_ratio,
            "excitation": exc_info,
            "integrator_limit_nm": 1.5 * gmax + 0.5 * scale,
            "amplitude_rad": np.max(np.abs(dev), axis=0), "torque_source": src,
            "friction_mode": fr_mode if (set(parts) & FRICTION_EFFECTS) else None,
            "smooth_friction_velocity_rad_s": v_s if (fr_mode == "smooth" or "asymmetric_friction" in parts) and
            (set(parts) & FRICTION_EFFECTS) else None,
            "duration_s": float(t[-1]), "n_samples": n, "torque_scale_rms_nm": scale}
    return {"robot": robot.name, "case": case, "seed": int(seed), "parts": parts, "t": t, "dev": dev,
            "hidden": hidden, "fx": fx, "cond": cond, "rng": rng, "friction_mode": fr_mode, "run": 0,
            "duration_request_s": float(duration_s), "amplitude_drawn_rad": amp}


def _repeat_case(robot: Robot, case: str, seed: int, duration_s: float, run: int) -> dict:
    """Run ``run`` (> 0) of a case: run 0's case (its main stream drawn through as in run 0, so the effect and
    conditions are run 0's) with the excitation's realisation from the run's own stream."""
    base = draw_case(robot, case, seed, duration_s)
    rng = np.random.default_rng(_seed_for(seed, robot.name, case) + [run])
    cond = copy.deepcopy(base["cond"])
    exc = cond["excitation"]
    dev, info = excitation(exc["kind"], rng, base["t"], base["amplitude_drawn_rad"], speed=exc["speed"])
    _within_limits(NominalModel(robot), base["t"], cond["sample_rate_hz"], dev)
    cond["excitation"] = info
    cond["amplitude_rad"] = np.max(np.abs(dev), axis=0)
    return {**base, "dev": dev, "cond": cond, "hidden": copy.deepcopy(base["hidden"]), "fx": copy.deepcopy(base["fx"]),
            "rng": rng, "run": run}


# ----------------------------------------------------------------------------- simulation
def _rig(robot: Robot, case: dict, effects: dict, record=False) -> Rig:
    e = dict(effects)
    e["_friction"] = case["fx"]["_friction"]
    if "saturation" in e:
        e["saturation"] = {"limit_nm": e["saturation"]["limit_nm"]}
    mode = case["friction_mode"]
    return Rig(robot, e, case["cond"]["physics_dt_s"], friction_mode=mode, record=record)


def _path_inertia_and_stiffness(rig: Rig, qs: np.ndarray, dq: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """Smallest effective inertia 1 / (M^-1)_jj and largest |dG_j/dq_j| of the rig over the poses ``qs``."""
    m = rig.m
    d = mujoco.MjData(m)
    M = np.zeros((m.nv, m.nv))
    sub = np.ix_(rig.dofs, rig.dofs)
    meff = np.full(rig.nj, np.inf)
    kg = np.zeros(rig.nj)
    for q in qs:
        d.qpos[:] = rig.d.qpos
        d.qpos[rig.qadr] = q
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        meff = np.minimum(meff, 1.0 / np.diag(np.linalg.inv(M[sub])))
        for k, (qa, dof) in enumerate(zip(rig.qadr, rig.dofs)):
            g = []
            for sgn in (1.0, -1.0):
                d.qpos[rig.qadr] = q
                d.qpos[qa] += sgn * dq
                mujoco.mj_forward(m, d)
                g.append(d.qfrc_bias[dof])
            kg[k] = max(kg[k], abs(g[0] - g[1]) / (2 * dq))
    return meff, kg


def _run(robot: Robot, case: dict, effects: dict, record: bool = False) -> dict:
    cond = case["cond"]
    nom = NominalModel(robot)
    rig = _rig(robot, case, effects, record)
    nj = rig.nj
    hold = rig.holding_torque()
    rig.set_rotor_hold(hold)
    u0 = rig.command_for_torque(hold)
    if rig.lag is not None:
        rig.lag.y = u0.copy()
    if rig.delay is not None:
        rig.delay.buf[:] = u0
    enc0 = quantize(rig.encoder_true(), cond["counts_per_turn"])
    # gains: a drive tuned on the real plant to be stable over the whole path: the smallest effective inertia
    # 1 / (M^-1)_jj on the path (rotor included) sets the bandwidth, and kp is at least 3 x the largest
    # gravity stiffness |dG_j/dq_j| on the path (a softer loop lets a light distal link fall).
    # A repeat run (run > 0) keeps run 0's gains (set in cond by _simulate_repeat)
    if not case.get("run"):
        Meff, Kg = _path_inertia_and_stiffness(rig, rig.q + case["dev"][:: max(1, len(case["dev"]) // 60)])
        if rig.rotor is not None:
            Meff = Meff + np.where(rig.rotor["mask"], rig.rotor["J"], 0.0)
        w = TWO_PI * cond["bandwidth_hz"]
        cond["kp"] = np.maximum(Meff * w * w, 3.0 * Kg)
        wj = np.sqrt(cond["kp"] / Meff)
        cond["kd"] = 2.0 * cond["damping_ratio"] * Meff * wj
        cond["ki"] = cond["kp"] * wj / cond["integral_ratio"] if cond["controller"] != "pd_gravity" else np.zeros(nj)
        cond["derivative_cutoff_hz"] = min(5.0 * cond["bandwidth_hz"], cond["sample_rate_hz"] / 4.0)
    gravity = None
    i0 = u0.copy()
    if cond["controller"] == "pd_gravity":   # nominal gravity at the encoder reading (knows no hidden effect)
        gravity = nom.gravity
        i0 = np.zeros(nj)
    t, dev = case["t"], case["dev"]
    q_ref = enc0 + dev
    dtl = t[1] - t[0]
    qd_ref = np.gradient(q_ref, dtl, axis=0)
    ff = np.zeros_like(q_ref)
    if cond["controller"] == "pid_ff":   # nominal inverse dynamics of the reference (knows no hidden effect)
        ff = nom.inverse(q_ref, qd_ref, np.gradient(qd_ref, dtl, axis=0))
        i0 = u0 - ff[0]
    ctrl = DriveController(cond["kp"], cond["ki"], cond["kd"], 1.0 / cond["sample_rate_hz"], nom.limit,
                           cond["derivative_cutoff_hz"], i0, enc0, gravity,
                           np.maximum(cond["integrator_limit_nm"], 1.2 * np.abs(i0)))
    n = len(t)
    Q = np.empty((n, nj))
    U = np.empty((n, nj))
    A = np.empty((n, nj))
    QT = np.empty((n, nj))
    sub = cond["substeps"]
    counts = cond["counts_per_turn"]
    for i in range(n):
        qe = quantize(rig.encoder_true(), counts)
        u = ctrl(qe, q_ref[i], qd_ref[i], ff[i])
        Q[i], U[i], QT[i] = qe, u, rig.q
        for s in range(sub):
            rig.step(u)
            if s == 0:
                A[i] = rig.applied
    return {"q": Q, "u": U, "applied": A, "q_true": QT, "rig": rig}


def _check(robot: Robot, case: dict, out: dict) -> str | None:
    """Why a run is unusable (None if fine): commands at the torque limit, a joint limit reached, tracking lost."""
    nom = NominalModel(robot)
    at_lim = np.mean(np.abs(out["u"]) >= 0.999 * nom.limit, axis=0)
    if np.any(at_lim > 0.01):
        return f"command at the torque limit in {100 * float(at_lim.max()):.1f} % of the samples"
    qt = out["q_true"]
    if np.any(qt < nom.range[:, 0] + 0.02) or np.any(qt > nom.range[:, 1] - 0.02):
        return "joint range reached"
    err = float(np.max(np.abs(qt - (qt[0] + case["dev"]))))
    if err > 1.0:
        return f"tracking lost ({err:.2f} rad)"
    return None


def simulate(case: dict, record: bool = False, attempts: int = 4) -> dict:
    """Closed-loop run of a drawn case (saturation limit from a pilot run without it).

    A run whose command sits at the torque limit, that reaches a joint limit or loses tracking is
    repeated with 0.8 x the loop bandwidth, 0.85 x the amplitude and nominal inverse-dynamics feed-forward
    (at most ``attempts`` runs). A repeat run (``case["run"]`` > 0) is simulated once with run 0's saturation
    limits and the controller of run 0's last attempt (:func:`_simulate_repeat`).
    """
    if case.get("run"):
        return _simulate_repeat(case, record, attempts)
    robot = ROBOTS[case["robot"]]
    hidden = case["hidden"]
    cond = case["cond"]
    bw0, dev0, kind0 = cond["bandwidth_hz"], case["dev"].copy(), cond["controller"]
    why = []
    for k in range(attempts):
        cond["bandwidth_hz"] = bw0 * 0.8 ** k
        case["dev"] = dev0 * 0.85 ** k
        cond["controller"] = kind0 if k == 0 else "pid_ff"
        if "saturation" in hidden:
            # pilot without saturation: L_j = the (1 - f) quantile of |u_j|, but at least 1.15 x the largest
            # gravity torque on the path (else the joint cannot hold the arm and it falls); saturate 1-2 pitch
            # joints where the pilot clips at least 3 % (else the one that clips most)
            s = hidden["saturation"]
            pilot = _run(robot, case, {kk: v for kk, v in hidden.items() if kk != "saturation"})
            au = np.abs(pilot["u"])
            L = np.maximum(np.quantile(au, 1.0 - s["target_fraction"], axis=0), 1.15 * s["_gmax"])
            frac = np.mean(au > L, axis=0)
            pitch = np.array([j in robot.pitch for j in robot.joints])
            ok = [j for j, f, p in zip(robot.joints, frac, pitch) if f >= 0.03 and p]
            if ok:
                s["mask"] = _subset(case["rng"], ok, robot.joints)
            else:
                s["mask"] = (np.arange(len(frac)) == int(np.argmax(np.where(pitch, frac, -1.0)))).astype(float)
            s["limit_nm"] = np.where(s["mask"] > 0, L, np.inf)
        out = _run(robot, case, hidden, record)
        bad = _check(robot, case, out)
        if bad is None:
            break
        why.append(bad)
    cond["attempts"] = len(why) + (1 if bad is None else 0)
    _finish(case, out, why, bad)
    return out


def _finish(case: dict, out: dict, why: list, bad: str | None) -> None:
    cond, hidden = case["cond"], case["hidden"]
    cond["rejected_runs"] = why
    cond["usable"] = bad is None
    cond["amplitude_rad"] = np.max(np.abs(case["dev"]), axis=0)
    if "saturation" in hidden:
        s = hidden["saturation"]
        msk = s["mask"] > 0
        s["clipped_fraction"] = np.where(msk, np.mean(np.abs(out["u"]) > s["limit_nm"], axis=0), 0.0)


PROTOCOL_KEYS = ("bandwidth_hz", "controller", "kp", "ki", "kd", "derivative_cutoff_hz")
"""What a repeat run takes over from run 0's last simulated attempt (besides the saturation joints and limits)."""


@functools.lru_cache(maxsize=8)
def _run0_protocol(robot: str, case: str, seed: int, duration_s: float, attempts: int) -> dict:
    """Run 0's case simulated: the controller of its last attempt, that attempt's index and the saturation
    joints and limits its pilot chose (recomputed from the seed, never taken from a caller's case dict)."""
    c0 = draw_case(ROBOTS[robot], case, seed, duration_s)
    sim = simulate(c0, attempts=attempts)
    cond = c0["cond"]
    sat = c0["hidden"].get("saturation")
    return {"cond": {k: copy.deepcopy(cond[k]) for k in PROTOCOL_KEYS}, "attempt": cond["attempts"] - 1,
            "attempts": cond["attempts"], "usable": cond["usable"], "noise_std": _noise_std(cond, sim)[1],
            "saturation": None if sat is None else {"mask": sat["mask"].copy(), "limit_nm": sat["limit_nm"].copy()}}


def _simulate_repeat(case: dict, record: bool, attempts: int) -> dict:
    robot = ROBOTS[case["robot"]]
    p = _run0_protocol(case["robot"], case["case"], case["seed"], case["duration_request_s"], attempts)
    cond, hidden = case["cond"], case["hidden"]
    cond.update(copy.deepcopy(p["cond"]))
    case["dev"] = case["dev"] * 0.85 ** p["attempt"]
    if p["saturation"] is not None:
        hidden["saturation"].update(mask=p["saturation"]["mask"].copy(), limit_nm=p["saturation"]["limit_nm"].copy())
    out = _run(robot, case, hidden, record)
    bad = _check(robot, case, out)
    cond["attempts"] = 1
    cond["run0_attempts"], cond["run0_usable"] = p["attempts"], p["usable"]
    case["noise_std_nm"] = p["noise_std"].copy()   # the same torque sensor as in run 0
    _finish(case, out, [] if bad is None else [bad], bad)
    return out


# ----------------------------------------------------------------------------- files
def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items() if not str(k).startswith("_")}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, (np.floating, float)):
        v = float(o)
        return v if math.isfinite(v) else None
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def _per_joint(x, joints):
    x = np.atleast_1d(np.asarray(x, float))
    if x.size == 1:
        x = np.full(len(joints), float(x[0]))
    return {j: float(v) for j, v in zip(joints, x)}


LIB_PARAMS = {
    "coulomb": {"torque_nm": "torque_nm"},
    "viscous": {"coeff_nms_per_rad": "coeff_nms_per_rad"},
    "stribeck": {"peak_nm": "peak_nm", "decay_s_per_rad": "decay_s_per_rad", "coulomb_nm": None},
    "load_friction": {"mu_r_m": "mu_r_m"},
    "armature": {"inertia_kgm2": "inertia_kgm2"},
    "lag": {"time_constant_s": "time_constant_s"},
    "sensor_offset": {"offset_rad": "offset_rad"},
    "torque_bias": {"bias_nm": None},
    "torque_gain": {"gain": None},
}


def answer_of(case: dict, sim: dict) -> dict:
    robot = ROBOTS[case["robot"]]
    js = robot.joints
    hidden = []
    for name, p in case["hidden"].items():
        entry: dict = {"effect": name}
        if name in LIB_PARAMS:
            entry["params"] = {k: _per_joint(p[k], js) for k in LIB_PARAMS[name] if k in p}
            entry["joints"] = [j for j in js if any(abs(entry["params"][k][j]) > 0 for k in entry["params"])]
        elif name == "payload":
            entry.update(params={"mass_kg": p["mass_kg"]}, body=p["body"], com_pos_m=p["pos_m"], radius_m=p["radius_m"],
                         joints=list(js))
        elif name == "link_mass":
            entry.update(params={"mass_error_frac": {p["joint"]: p["frac"]}}, body=p["body"], joints=[p["joint"]])
        elif name == "delay":
            entry.update(params={"delay_s": p["delay_s"]}, physics_steps=p["steps"], joints=list(js))
        elif name == "saturation":
            msk = p["mask"] > 0
            entry.update(params={"limit_nm": {j: float(v) for j, v, mm in zip(js, p["limit_nm"], msk) if mm}},
                         clipped_fraction={j: float(v) for j, v, mm in zip(js, p["clipped_fraction"], msk) if mm},
                         target_fraction=p["target_fraction"], joints=[j for j, mm in zip(js, msk) if mm])
        elif name in ("elasticity", "backlash"):
            msk = p["mask"] > 0
            sel = lambda a: {j: float(v) for j, v, mm in zip(js, a, msk) if mm}  # noqa: E731
            prm = {"rotor_inertia_kgm2": sel(p["rotor_inertia_kgm2"])}
            if name == "elasticity":
                prm["compliance_rad_per_nm"] = sel(p["compliance_rad_per_nm"])
            else:
                prm["half_gap_rad"] = sel(p["half_gap_rad"])
            entry.update(params=prm, stiffness_nm_per_rad=sel(p["stiffness_nm_per_rad"]),
                         damping_nms_per_rad=sel(p["damping_nms_per_rad"]), joints=[j for j, mm in zip(js, msk) if mm])
        elif name == "cogging":
            msk = p["mask"] > 0
            entry.update(params={"amplitude_nm": {j: float(v) for j, v, mm in zip(js, p["amplitude_nm"], msk) if mm},
                                 "periods_per_turn": {j: float(v) for j, v, mm in zip(js, p["periods_per_turn"], msk)
                                                      if mm},
                                 "phase_rad": {j: float(v) for j, v, mm in zip(js, p["phase_rad"], msk) if mm}},
                         joints=[j for j, mm in zip(js, msk) if mm])
        elif name == "friction_drift":
            entry.update(params={"start_nm": _per_joint(p["start_nm"], js), "fall_fraction": p["fall"],
                                 "time_constant_s": p["tau_s"]}, joints=list(js))
        elif name == "asymmetric_friction":
            entry.update(params={"plus_nm": _per_joint(p["plus_nm"], js), "minus_nm": _per_joint(p["minus_nm"], js)},
                         joints=list(js))
        hidden.append(entry)
    cond = dict(case["cond"])
    for k in ("kp", "ki", "kd", "amplitude_rad", "torque_scale_rms_nm", "integrator_limit_nm"):
        cond[k] = _per_joint(cond[k], js)
    return _jsonable({"format": "huminitive-generalization-answer", "generator": "eval/generalization/independent_sim.py",
                      "robot": robot.name, "mjcf": str(robot.path.relative_to(REPO)), "builtin": robot.builtin,
                      "joints": list(js), "case": case["case"], "seed": case["seed"], "run": case.get("run", 0),
                      "hidden": hidden, "conditions": cond, "noise_std_nm": _per_joint(sim["noise_std"], js)})


def _noise_std(cond: dict, sim: dict) -> tuple[np.ndarray, np.ndarray]:
    """The logged torque column without noise, and the noise std: the noise fraction of its RMS per joint."""
    clean_tau = sim["u"] if cond["torque_source"] == "command" else sim["applied"]
    rms = np.sqrt(np.mean(clean_tau ** 2, axis=0))
    return clean_tau, cond["torque_noise_frac_of_rms"] * rms


def write_measurement(csv_path: Path, t, joints, q, tau, sample_rate_hz, torque_source, notes) -> tuple[Path, Path]:
    """The toolkit's measurement format, version 1, written here (not with Measurement.save)."""
    csv_path = Path(csv_path)
    cols = ["t"] + [f"q_{j}" for j in joints] + [f"tau_{j}" for j in joints]
    table = np.column_stack([t, q, tau])
    lines = [",".join(cols)]
    fmt = ",".join(["%.9f"] + ["%.12g"] * (2 * len(joints)))
    lines += [fmt % tuple(row) for row in table]
    csv_path.write_text("\n".join(lines) + "\n")
    side = {"format": "huminitive-measurement", "version": 1, "joints": list(joints),
            "units": {"t": "s", "q": "rad", "tau": "N m"}, "sample_rate_hz": float(sample_rate_hz),
            "input": "torque", "torque_source": torque_source, "notes": notes}
    js = csv_path.with_suffix(".json")
    js.write_text(json.dumps(side, indent=2) + "\n")
    return csv_path, js


def generate(robot_name: str, case_name: str, seed: int, out_dir: str | Path, duration_s: float = 20.0,
             record: bool = False, run: int = 0) -> dict:
    """Draw, simulate and write one case; returns paths, answer (and the raw simulation if ``record``).

    ``run`` > 0: a repeat run of the same robot and hidden effect (see :func:`draw_case`); its files are
    ``<stem>__r{run}.*``."""
    robot = ROBOTS[robot_name]
    case = draw_case(robot, case_name, seed, duration_s, run=run)
    sim = simulate(case, record=record)
    cond = case["cond"]
    src = cond["torque_source"]
    clean_tau, std = _noise_std(cond, sim)
    if case.get("run"):
        std = case["noise_std_nm"]
    rng = case["rng"]
    tau = clean_tau + rng.normal(size=clean_tau.shape) * std
    sim["noise_std"] = std
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = f"{robot_name}__{case_name.replace('+', '_and_')}__s{seed}" + (f"__r{run}" if run else "")
    notes = (f"generalization benchmark data from eval/generalization/independent_sim.py (independent of "
             f"huminitive_env.identify); robot {robot_name}; torque column = {src} torque; the hidden truth is kept "
             "in a separate file")
    csv_path, side = write_measurement(out_dir / f"{stem}.csv", case["t"], robot.joints, sim["q"], tau,
                                       cond["sample_rate_hz"], src, notes)
    ans = answer_of(case, sim)
    ans_path = out_dir / f"{stem}.answer.json"
    ans_path.write_text(json.dumps(ans, indent=2, allow_nan=False) + "\n")
    out = {"csv": csv_path, "sidecar": side, "answer_path": ans_path, "answer": ans}
    if record:
        out.update(sim=sim, case=case, tau_logged=tau)
    return out
