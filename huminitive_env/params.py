"""The one typed parameter layer of huminitive-env.

Geometry, masses, joint ranges and torque limits live in the MJCF (``assets/``) and are
read from the compiled model (see :mod:`huminitive_env.arm`). Every physics number that
MJCF cannot express natively lives here, once, as a frozen dataclass with units in the
field names:

* :class:`JointFriction` -- the paper's combined joint friction (eqs. 4-5, Table 3);
* :class:`PinJointFriction` -- the same law with a load-dependent Coulomb part built on the
  paper's tribometer (section 3, 4.2): ``tau_c = mu * r_pin * |F_joint|``;
* :class:`FrictionWear` -- drift of the Coulomb friction over operating time (run-in, wear);
* :class:`PIDGains` -- the paper's eq. 7 controller gains;
* :class:`FingerParams` / :class:`GraspParams` -- the soft viscoelastic finger of section 1.4.

Dataclasses are immutable; use :func:`dataclasses.replace` (or the ``scaled`` helpers) to
derive variants. Every constructor validates its numbers and raises ``ValueError`` with
the offending field named.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Mapping

__all__ = [
    "JointFriction",
    "PinJointFriction",
    "FrictionWear",
    "PIN_FRICTION_COEFF_RANGE",
    "PIN_FRICTION_COEFF",
    "PIDGains",
    "FingerParams",
    "GraspParams",
    "ArmParams",
    "ObjectParams",
    "RollerParams",
    "ENV_JOINT_FRICTION",
    "EGG",
    "TOMATO",
    "OBJECTS",
]


def _check_finite(obj, *, positive: tuple[str, ...] = (), nonnegative: tuple[str, ...] = ()) -> None:
    for name in positive + nonnegative:
        v = getattr(obj, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{type(obj).__name__}.{name} must be a number, got {v!r}")
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            if not math.isfinite(v):
                raise ValueError(f"{type(obj).__name__}.{f.name} must be finite, got {v!r}")
    for name in positive:
        if not getattr(obj, name) > 0:
            raise ValueError(f"{type(obj).__name__}.{name} must be > 0, got {getattr(obj, name)!r}")
    for name in nonnegative:
        if not getattr(obj, name) >= 0:
            raise ValueError(f"{type(obj).__name__}.{name} must be >= 0, got {getattr(obj, name)!r}")


@dataclass(frozen=True)
class JointFriction:
    """Combined Coulomb + viscous + Stribeck joint friction (paper eqs. 4-5, Table 3).

    This is MATLAB Simscape's *Rotational Friction* block, the paper's ref. [56]::

        |w| >= w_th:  tau_f(w) = (tau_c + (tau_brk - tau_c) exp(-c_tr |w|)) sign(w) + f w
        |w| <  w_th:  tau_f(w) = w * tau_f(w_th) / w_th          (linear region)

    The paper's Table 3 labels are mixed up: its ``c_v = 0.001 N m s/rad`` is the viscous
    coefficient ``f`` (units N m s/rad) and its ``c_trans = 10 s/rad`` is the coefficient in
    the exponent (units s/rad), whatever eq. 4 calls them. With these numbers
    ``tau_f(w_th) = 24.995 N m``, the table's "threshold breakaway torque".
    """

    breakaway_torque_nm: float = 25.0
    """tau_brk: peak static (breakaway) friction torque [N m]."""
    coulomb_torque_nm: float = 20.0
    """tau_c: kinetic Coulomb friction torque [N m]."""
    viscous_coeff_nms_per_rad: float = 0.001
    """f: viscous friction coefficient [N m s/rad] (Table 3's "c_v")."""
    transition_coeff_s_per_rad: float = 10.0
    """c_tr: Stribeck decay coefficient in the exponent [s/rad] (Table 3's "c_trans")."""
    linear_threshold_rad_s: float = 1e-4
    """w_th: half-width of the linear region around zero velocity [rad/s]."""

    def __post_init__(self) -> None:
        _check_finite(
            self,
            positive=("linear_threshold_rad_s",),
            nonnegative=(
                "breakaway_torque_nm",
                "coulomb_torque_nm",
                "viscous_coeff_nms_per_rad",
                "transition_coeff_s_per_rad",
            ),
        )
        if self.breakaway_torque_nm < self.coulomb_torque_nm:
            raise ValueError(
                "JointFriction.breakaway_torque_nm must be >= coulomb_torque_nm "
                f"({self.breakaway_torque_nm} < {self.coulomb_torque_nm})"
            )

    @property
    def threshold_torque_nm(self) -> float:
        """tau_br.thr = tau_f(w_th), the torque at the edge of the linear region [N m]."""
        w = self.linear_threshold_rad_s
        return (
            self.coulomb_torque_nm
            + (self.breakaway_torque_nm - self.coulomb_torque_nm) * math.exp(-self.transition_coeff_s_per_rad * w)
            + self.viscous_coeff_nms_per_rad * w
        )

    def scaled(self, factor: float) -> "JointFriction":
        """All torques and the viscous coefficient multiplied by ``factor`` (shape kept)."""
        if not (math.isfinite(factor) and factor >= 0):
            raise ValueError(f"friction scale factor must be finite and >= 0, got {factor!r}")
        return dataclasses.replace(
            self,
            breakaway_torque_nm=self.breakaway_torque_nm * factor,
            coulomb_torque_nm=self.coulomb_torque_nm * factor,
            viscous_coeff_nms_per_rad=self.viscous_coeff_nms_per_rad * factor,
        )

    @classmethod
    def none(cls) -> "JointFriction":
        """A frictionless joint (all torques zero)."""
        return cls(breakaway_torque_nm=0.0, coulomb_torque_nm=0.0, viscous_coeff_nms_per_rad=0.0)


ENV_JOINT_FRICTION = JointFriction(breakaway_torque_nm=0.5, coulomb_torque_nm=0.4, viscous_coeff_nms_per_rad=2.0)
"""The pick-place environment's default joint friction: eqs. 4-5 with Table 3's transition
coefficient (10 s/rad), linear threshold (1e-4 rad/s) and breakaway/Coulomb ratio (1.25), but
torques and viscous coefficient for a small geared arm:

* Table 3's 25 N m (an assumed value in the paper) gives the paper's PID (P = 144.7 N m/rad) a
  stick band of 25/144.7 = 0.17 rad, 6-9 cm at the tool (measured), so no 2 cm placement is
  possible; at 0.5 N m the band is 3.5 mrad.
* Table 3's viscous 0.001 N m s/rad leaves the paper's PID (D = 0.01 N m s/rad) almost undamped
  on this arm (damping ratio ~0.001); 2 N m s/rad, the order of a geared motor's back-EMF
  damping, gives ~0.15 and the PID then tracks without ringing.

Pass ``joint_friction=JointFriction()`` to the environment for Table 3 itself."""


PIN_FRICTION_COEFF_RANGE = (0.08, 0.11)
"""Friction coefficient of grease-lubricated steel pin-and-bush contacts once stabilised (paper
section 4.2: reciprocating micro-friction tribometer, molybdenum grease, 25-45 N, 10 min tests,
stable after 200-300 s) [-]."""
PIN_FRICTION_COEFF = 0.5 * (PIN_FRICTION_COEFF_RANGE[0] + PIN_FRICTION_COEFF_RANGE[1])
"""Default mu of :class:`PinJointFriction`: the middle of the measured range (0.095) [-]."""


@dataclass(frozen=True)
class PinJointFriction:
    """Load-dependent joint friction of a lubricated pin-and-bush joint (paper sections 3 and 4.2).

    The Coulomb part of eqs. 4-5 is not a constant but the sliding friction of the pin in its
    bush, which grows with the force the joint transmits (gravity, payload, acceleration)::

        tau_c(t)      = mu * r_pin * |F_joint(t)|
        dry bound     = tau_c(t) + tau_s exp(-c_tr |w|)           (-> dof_frictionloss)
        viscous       = f w                                        (-> dof_damping)

    ``|F_joint|`` is the magnitude of the force the parent body exerts on the joint's child body,
    from the simulation itself (MuJoCo's ``cfrc_int`` through ``mj_rnePostConstraint``; see
    :func:`huminitive_env.friction.joint_reaction_force_n`). The Stribeck part ``tau_s =
    tau_brk - tau_c`` of the constant model, its decay ``c_tr`` and the viscous ``f`` are kept
    unchanged (build one from a :class:`JointFriction` with :meth:`from_joint_friction`).

    **Pin radius.** ``pin_radius_m=None`` (default) derives it from the arm's geometry, itself
    Table 4's masses and lengths: each link is an Al6061 cylinder of radius
    ``sqrt(m / (rho pi L))`` (``assets/huminitive_arm/README.md``), and the pin is given half
    the radius of the thinner of the two links it joins, so pin and bush wall share that link's
    section (:func:`huminitive_env.friction.pin_radius_from_geometry`). On the arm: yaw and
    shoulder 5.9 mm (the 0.14 kg upper arm, 11.8 mm), elbow and wrist 4.2 mm (the 0.257 kg
    forearm, 8.5 mm).
    """

    friction_coeff: float = PIN_FRICTION_COEFF
    """mu: pin-bush sliding friction coefficient [-] (paper: 0.08-0.11 once stabilised)."""
    pin_radius_m: float | None = None
    """r_pin: radius of the pin at which the friction force acts [m]; None: from the geometry."""
    stribeck_torque_nm: float = ENV_JOINT_FRICTION.breakaway_torque_nm - ENV_JOINT_FRICTION.coulomb_torque_nm
    """tau_s = tau_brk - tau_c: extra static friction at rest, decaying with speed [N m]."""
    viscous_coeff_nms_per_rad: float = ENV_JOINT_FRICTION.viscous_coeff_nms_per_rad
    """f: viscous friction coefficient [N m s/rad]."""
    transition_coeff_s_per_rad: float = ENV_JOINT_FRICTION.transition_coeff_s_per_rad
    """c_tr: Stribeck decay coefficient in the exponent [s/rad]."""
    linear_threshold_rad_s: float = ENV_JOINT_FRICTION.linear_threshold_rad_s
    """w_th of the paper's linear region (kept for the analytic law; the constraint route replaces it) [rad/s]."""

    def __post_init__(self) -> None:
        for name in ("friction_coeff", "stribeck_torque_nm", "viscous_coeff_nms_per_rad",
                     "transition_coeff_s_per_rad", "linear_threshold_rad_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"PinJointFriction.{name} must be a number, got {v!r}")
        _check_finite(
            self,
            positive=("linear_threshold_rad_s",),
            nonnegative=("friction_coeff", "stribeck_torque_nm", "viscous_coeff_nms_per_rad",
                         "transition_coeff_s_per_rad"),
        )
        if self.friction_coeff > 1.0:
            raise ValueError("PinJointFriction.friction_coeff must be <= 1 (lubricated steel on steel: "
                             f"0.08-0.11 measured), got {self.friction_coeff!r}")
        r = self.pin_radius_m
        if r is not None and (isinstance(r, bool) or not isinstance(r, (int, float))
                              or not (math.isfinite(r) and 0 < r <= 0.1)):
            raise ValueError(f"PinJointFriction.pin_radius_m must be None or in (0, 0.1] m, got {r!r}")

    @classmethod
    def from_joint_friction(cls, base: JointFriction, friction_coeff: float = PIN_FRICTION_COEFF,
                            pin_radius_m: float | None = None) -> "PinJointFriction":
        """The pin model with ``base``'s Stribeck and viscous parts (its constant ``tau_c`` is replaced)."""
        if not isinstance(base, JointFriction):
            raise ValueError(f"base must be a JointFriction, got {type(base).__name__}")
        return cls(friction_coeff=friction_coeff, pin_radius_m=pin_radius_m,
                   stribeck_torque_nm=base.breakaway_torque_nm - base.coulomb_torque_nm,
                   viscous_coeff_nms_per_rad=base.viscous_coeff_nms_per_rad,
                   transition_coeff_s_per_rad=base.transition_coeff_s_per_rad,
                   linear_threshold_rad_s=base.linear_threshold_rad_s)

    def at_load(self, reaction_force_n: float, pin_radius_m: float | None = None) -> JointFriction:
        """The constant-parameter law this joint has at a fixed transmitted force [N]."""
        r = self.pin_radius_m if self.pin_radius_m is not None else pin_radius_m
        if r is None:
            raise ValueError("pin_radius_m is derived from the geometry: pass the joint's radius")
        tc = self.friction_coeff * r * abs(float(reaction_force_n))
        return JointFriction(breakaway_torque_nm=tc + self.stribeck_torque_nm, coulomb_torque_nm=tc,
                             viscous_coeff_nms_per_rad=self.viscous_coeff_nms_per_rad,
                             transition_coeff_s_per_rad=self.transition_coeff_s_per_rad,
                             linear_threshold_rad_s=self.linear_threshold_rad_s)


FIG15_STABILISATION_S = 250.0
"""Middle of the paper's "stabilised in 200-300 s into the test" (section 4.2, Fig. 15) [s]."""


@dataclass(frozen=True)
class FrictionWear:
    """Drift of the joints' Coulomb friction over operating time: run-in relaxation plus linear wear.

    The Coulomb part (``mu`` of a :class:`PinJointFriction`, ``tau_c`` of a
    :class:`JointFriction`; Stribeck and viscous parts unchanged) is multiplied by::

        factor(t) = 1 + (run_in_factor - 1) exp(-t / run_in_time_constant_s) + wear_per_hour * t / 3600

    with ``t`` the accumulated simulated operating time [s] (summed over episodes).

    Sources: the paper's tribometer (section 4.2, Fig. 15) shows the friction coefficient
    stabilising 200-300 s into a 10-minute test; an exponential whose excess has decayed to 5 %
    (``e^-3``) at the middle of that window, 250 s, has the time constant 250 / 3 = 83.3 s (200 s
    and 300 s give 67 s and 100 s). The paper gives the stabilised values (0.08-0.11), not the
    run-in start, so ``run_in_factor`` is an assumption (default 1.0: no run-in; > 1 a
    running-in contact that settles, < 1 a cold start that warms up). The paper notes only that
    "with continued usage ... wear in the joint will alter friction": ``wear_per_hour`` (default
    0) is a user's rate for robustness studies, not a measured value.
    """

    run_in_factor: float = 1.0
    """factor(0): Coulomb friction of a fresh joint relative to the stabilised value [-]."""
    run_in_time_constant_s: float = FIG15_STABILISATION_S / 3.0
    """Time constant of the run-in relaxation [s] (Fig. 15: 5 % at 250 s -> 83.3 s)."""
    wear_per_hour: float = 0.0
    """Linear growth of the factor per hour of operating time [1/h], >= 0 (a linear fall would
    make friction negative eventually: model friction that falls with use by run_in_factor > 1)."""

    def __post_init__(self) -> None:
        for name in ("run_in_factor", "run_in_time_constant_s", "wear_per_hour"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"FrictionWear.{name} must be a number, got {v!r}")
        _check_finite(self, positive=("run_in_factor", "run_in_time_constant_s"), nonnegative=("wear_per_hour",))

    def factor(self, operating_time_s: float) -> float:
        """Multiplier of the Coulomb friction after ``operating_time_s`` of operation [-]."""
        t = float(operating_time_s)
        if not (math.isfinite(t) and t >= 0):
            raise ValueError(f"operating time must be finite and >= 0 s, got {operating_time_s!r}")
        f = 1.0 + (self.run_in_factor - 1.0) * math.exp(-t / self.run_in_time_constant_s) \
            + self.wear_per_hour * t / 3600.0
        return f

    def time_for_factor(self, target: float) -> float:
        """Operating time [s] at which the wear term alone reaches ``target`` (run-in settled)."""
        if not self.wear_per_hour > 0:
            raise ValueError("time_for_factor needs wear_per_hour > 0")
        if not target >= 1.0:
            raise ValueError(f"target factor must be >= 1, got {target!r}")
        return (target - 1.0) / self.wear_per_hour * 3600.0


@dataclass(frozen=True)
class PIDGains:
    """Parallel PID with filtered derivative, Simulink form (paper eq. 7)::

        C(s) = P + I / s + D * N / (1 + N / s)

    Defaults are the paper's tuned gains. Units for a revolute joint driven by torque:
    P [N m/rad], I [N m/(rad s)], D [N m s/rad], N [1/s].
    """

    p: float = 144.7
    i: float = 2.4
    d: float = 0.01
    n: float = 2963.35
    integrator_limit_nm: float = 10.0
    """Anti-windup: the integral term I*int(e) is clamped to +-this torque [N m]."""

    def __post_init__(self) -> None:
        _check_finite(self, nonnegative=("p", "i", "d", "integrator_limit_nm"), positive=("n",))


@dataclass(frozen=True)
class FingerParams:
    """One soft viscoelastic finger of the gripper (paper section 1.4, Fig. 3, eq. 6).

    The finger body (mass ``mass_kg``) carries a pad joined to it by a spring ``Ks`` in
    parallel with a damper ``Rd`` (Kelvin-Voigt pad); the pad touches the object through an
    interface with viscous friction ``Rf`` and dry friction ``F = mu * N**m``.
    """

    mass_kg: float = 0.02
    """Mf: finger mass [kg]. The paper gives no value; 20 g is an assumed light finger."""
    stiffness_n_per_m: float = 200.0
    """Ks: pad spring stiffness [N/m]. Default 200 N/m: 5 mm of pad travel at the paper's 1 N.
    Table 5's 10..20 N/m would need 5..10 cm of pad travel at 1 N, which no finger pad has;
    the bond-graph study (huminitive_env.bondgraph) uses Table 5's values explicitly."""
    damping_ns_per_m: float = 5.0
    """Rd: pad damper [N s/m] (Table 5 range 5..20)."""
    interface_damping_ns_per_m: float = 5.0
    """Rf: viscous friction of the pad-object interface [N s/m] (Table 5 range 5..20)."""
    friction_coeff: float = 1.0
    """mu in F = mu * N**m (eq. 6) [N**(1-m)]."""
    friction_exponent: float = 0.3
    """m in F = mu * N**m (eq. 6), about 0.3 for human-finger-like pads [-]."""

    def __post_init__(self) -> None:
        _check_finite(
            self,
            positive=("mass_kg", "stiffness_n_per_m", "friction_exponent"),
            nonnegative=("damping_ns_per_m", "interface_damping_ns_per_m", "friction_coeff"),
        )
        if self.friction_exponent > 1.0:
            raise ValueError(f"FingerParams.friction_exponent must be in (0, 1], got {self.friction_exponent}")


@dataclass(frozen=True)
class GraspParams:
    """A three-finger grasp of one object (paper section 4.3)."""

    fingers: tuple[FingerParams, FingerParams, FingerParams] = field(
        default_factory=lambda: (FingerParams(), FingerParams(), FingerParams())
    )
    object_mass_kg: float = 0.100
    """Mo: grasped object mass [kg] (paper: 100 g)."""
    grip_force_n: float = 1.0
    """Sf: squeeze force of each finger drive [N] (paper: about 1 N per finger)."""
    gravity_m_s2: float = 9.81
    """|g| [m/s^2]; Se = Mo * g."""

    def __post_init__(self) -> None:
        if len(self.fingers) != 3:
            raise ValueError(f"GraspParams.fingers must hold 3 FingerParams, got {len(self.fingers)}")
        _check_finite(self, positive=("object_mass_kg",), nonnegative=("grip_force_n", "gravity_m_s2"))

    @classmethod
    def uniform(cls, finger: FingerParams | None = None, **kwargs) -> "GraspParams":
        """Three identical fingers."""
        f = finger or FingerParams()
        return cls(fingers=(f, f, f), **kwargs)


@dataclass(frozen=True)
class ArmParams:
    """Per-joint friction and PID gains of the arm, keyed by MJCF joint name.

    Joints missing from a mapping get the class default (the paper's values).
    """

    friction: Mapping[str, "JointFriction | PinJointFriction"] = field(default_factory=dict)
    """Per joint: the constant-parameter law (:class:`JointFriction`) or the load-dependent pin
    law (:class:`PinJointFriction`)."""
    pid: Mapping[str, PIDGains] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for j, f in dict(self.friction).items():
            if not isinstance(f, (JointFriction, PinJointFriction)):
                raise ValueError(f"ArmParams.friction[{j!r}] must be a JointFriction or a PinJointFriction, "
                                 f"got {type(f).__name__}")
        for j, g in dict(self.pid).items():
            if not isinstance(g, PIDGains):
                raise ValueError(f"ArmParams.pid[{j!r}] must be PIDGains, got {type(g).__name__}")

    def friction_for(self, joint: str) -> "JointFriction | PinJointFriction":
        return self.friction.get(joint, JointFriction())

    def pid_for(self, joint: str) -> PIDGains:
        return self.pid.get(joint, PIDGains())

    @classmethod
    def uniform(cls, joints, friction: "JointFriction | PinJointFriction | None" = None,
                pid: PIDGains | None = None) -> "ArmParams":
        fr = friction or JointFriction()
        g = pid or PIDGains()
        return cls(friction={j: fr for j in joints}, pid={j: g for j in joints})


@dataclass(frozen=True)
class ObjectParams:
    """Material numbers of a graspable object that MJCF cannot hold (see assets/objects/README.md).

    Geometry, mass and contact stiffness live in the object's MJCF file
    (``assets/objects/<name>.xml``). Damage ends an episode as a failure.
    """

    name: str
    pad_friction_scale: float
    """Multiplies the pad's ``FingerParams.friction_coeff`` on this surface [-] (rough > 1)."""
    break_force_n: float | None = None
    """Crack when any contact normal force on the object exceeds this [N] (None: cannot break)."""
    bruise_indentation_m: float | None = None
    """Bruise when any contact indents the object deeper than this [m] (None: cannot bruise)."""
    contact_stiffness_n_per_m: float | None = None
    """Compliant object: normal contact stiffness [N/m] (None: the MJCF's solref is used)."""
    contact_damping_ratio: float = 1.0
    """Damping of the compliant contact relative to critical for each contact's mass [-]."""

    def __post_init__(self) -> None:
        _check_finite(self, positive=("pad_friction_scale",), nonnegative=("contact_damping_ratio",))
        for name in ("break_force_n", "bruise_indentation_m", "contact_stiffness_n_per_m"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ValueError(f"ObjectParams.{name} must be > 0 or None, got {v!r}")


EGG = ObjectParams("egg", pad_friction_scale=1.25, break_force_n=25.0)
"""Raw hen egg: rough shell; cracks above 25 N (lower end of quasi-static shell strength)."""
TOMATO = ObjectParams("tomato", pad_friction_scale=0.7, bruise_indentation_m=0.003,
                      contact_stiffness_n_per_m=1500.0)
"""Ripe tomato: smooth skin, 1500 N/m contact stiffness; bruises beyond 3 mm indentation (4.5 N)."""
OBJECTS = {"egg": EGG, "tomato": TOMATO}


@dataclass(frozen=True)
class RollerParams:
    """Drive of the rolling fingertips (paper section 3: planetary gears in two of the fingers
    turn a grasped object in the grasp).

    Fingers 1 and 2 carry a roller whose contact moves along the approach axis, driven through a
    planetary gear by a rate-commanded position servo; finger 3 keeps its plain pad, the pivot
    of the turn about the grasp axis (``scene_builder.add_rolling_fingertips``). The roller's
    geometry, mass and armature are MJCF defaults (``assets/huminitive_gripper/rolling_fingertip.xml``);
    the servo's numbers live here and are written into the model by
    :func:`huminitive_env.scene_builder.build_pickplace_spec` (``rolling_fingertips=``).

    Servo law per driven roller (MuJoCo ``intvelocity`` actuator: the rate command ``w_cmd``
    is integrated into a setpoint ``q*`` at every physics step, so a zero command holds the
    roller's angle stiffly instead of letting it creep)::

        dq*/dt = w_cmd,  w_cmd in [-w_max, w_max]
        tau = clip(kp (q* - q) - kv dq/dt, -tau_max, tau_max)
    """

    max_rate_rad_s: float = 10.0
    """w_max: roller rate at roll action +-1 [rad/s]: 60 mm/s of surface speed on the 6 mm roller,
    which turns the tomato (contacts 24.7 mm from the grasp axis) at up to 2.2 rad/s (measured,
    ``docs/in_grasp_rotation.md``)."""
    position_gain_nm_per_rad: float = 0.05
    """kp: servo stiffness at the roller [N m/rad] (motor gain times the gear ratio squared)."""
    damping_nms_per_rad: float = 5e-4
    """kv: servo damping at the roller [N m s/rad]; about 0.7 of critical for kp with the roller's
    2e-6 kg m^2 armature plus its share of a held egg's inertia (about 3e-6 kg m^2 in all)."""
    torque_limit_nm: float = 0.02
    """tau_max: roller torque limit [N m] (motor stall torque times the gear ratio). 20 mN m
    at the 6 mm roller is 3.3 N of tangential force, above the pad friction bound at the
    baseline's 1-1.5 N grip (about 1 N), so the pad's friction, not the motor, limits the turn."""

    def __post_init__(self) -> None:
        _check_finite(self, positive=("max_rate_rad_s", "position_gain_nm_per_rad", "torque_limit_nm"),
                      nonnegative=("damping_nms_per_rad",))
