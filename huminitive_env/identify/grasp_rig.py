"""The grasp test rig: the paper's three-finger grasp (Table 5 / Fig. 6 bond graph) in joint space.

``builtin:huminitive_grasp_rig`` (:data:`GRASP_RIG`) is an MJCF generated from the one
parameter layer (:class:`~huminitive_env.params.GraspParams`, its three
:class:`~huminitive_env.params.FingerParams`; no number is copied here). Its identified
joints, each with one motor, are

========  =====  ===========================================================================
joint     unit   meaning
========  =====  ===========================================================================
``pad_a`` m      compression of finger a's pad against the object along its normal (0 =
``pad_b``        touching, > 0 = squeezing); the finger body (``FingerParams.mass_kg``) sits
``pad_c``        on a slide joint of stiffness ``Ks`` and damping ``Rd`` (the Kelvin-Voigt
                 pad); its motor (gear 1) is the finger drive ``Sf`` = grip force [N]
``lift``  m      the object's height (``GraspParams.object_mass_kg`` under
                 ``GraspParams.gravity_m_s2``); its motor is a pull force [N] (a pull-out
                 test / reciprocating tribometer); damping ``sum Rf_i`` (the interface's
                 viscous friction, Table 5's ``R:Rf``)
========  =====  ===========================================================================

Why joint space: every coordinate of the rig is one bond-graph state of Table 5's graph
(finger momentum and pad compression per finger, object momentum along the sliding
direction), so the generic identification machinery (hinge/slide joints with one motor each,
inverse dynamics in free motion) applies unchanged and every parameter is identifiable from
drive forces and encoder positions. The dry interface friction ``F = mu sum N_i^m`` (eq. 6)
is not in the MJCF: it is the library effect ``contact_friction``
(:mod:`huminitive_env.identify.effects_grasp`), which couples the pads' normal forces to the
object's sliding.

What it leaves out: the object's motion normal to the pads (a symmetric grasp whose three
normal forces balance; the rig holds the object centred), pad shear compliance (Table 5's
``Ksz``/``Rdz``, in series with the interface), contact loss geometry (a pad joint's spring
also acts at negative compression: the excitation keeps the pads at or above touch; the
friction law clips ``N`` at 0), and the interface's viscous term ``Rf`` acting only during
contact (here it always acts). The finger positions in the file are visual only.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

from huminitive_env.params import GraspParams, ObjectParams

__all__ = ["GRASP_RIG", "PAD_JOINTS", "LIFT_JOINT", "grasp_rig_xml", "write_grasp_rig", "pad_joints",
           "slide_joints", "joint_damping", "is_grasp_model", "grasp_rig_model", "contact_phases", "NO_CONTACT_FRAC",
           "SQUEEZE_RATE_FRAC_PER_S"]

GRASP_RIG = "builtin:huminitive_grasp_rig"
PAD_JOINTS = ("pad_a", "pad_b", "pad_c")
LIFT_JOINT = "lift"
_SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)


@lru_cache(maxsize=1)
def _dry_friction_softness() -> tuple[str, str]:
    """The arm MJCF's dry-friction constraint softness (solreffriction, solimpfriction), read from
    the arm's file so that the one value (assets/huminitive_arm/robot.xml) serves both models."""
    from huminitive_env.assets_path import arm_robot_xml

    m = mujoco.MjModel.from_xml_path(str(arm_robot_xml()))
    ref = " ".join(f"{x:.6g}" for x in m.dof_solref[0])
    imp = " ".join(f"{x:.6g}" for x in m.dof_solimp[0])
    return ref, imp


def grasp_rig_xml(grasp: GraspParams | None = None, obj: ObjectParams | None = None,
                  timestep_s: float = 0.002) -> str:
    """The rig's MJCF text from ``grasp`` (default ``GraspParams()``).

    ``obj`` only names the object (its surface scale ``pad_friction_scale`` enters through the
    ``contact_friction`` effect, see :func:`grasp_rig_model`). ``timestep_s`` is the physics
    step and the sample period of generated data (one step per sample, like the arm).

    Damping is split: half as joint damping (integrated implicitly by MuJoCo's Euler step, i.e.
    with the end-of-step velocity), half as the damping of a one-joint fixed tendon
    ``damper_<joint>`` (explicit: start-of-step velocity). Together the damping force uses the
    mean of the two, which is exactly the central-difference velocity the inverse-dynamics
    residual uses. With all of it implicit (or all explicit) the step would differ from the
    inverse dynamics by ``+-Rd h/2`` times the acceleration: an armature-like residual of 15 %
    of the object's inertia, because the pad and interface damping time constants
    (``Mf / Rd`` = 4 ms, ``Mo / sum Rf`` = 7 ms) are only two or three samples.
    """
    g = grasp or GraspParams()
    if not (math.isfinite(timestep_s) and 0 < timestep_s <= 0.01):
        raise ValueError(f"timestep_s must be in (0, 0.01] s, got {timestep_s!r}")
    ref, imp = _dry_friction_softness()
    rf_total = sum(f.interface_damping_ns_per_m for f in g.fingers)
    name = obj.name if obj is not None else "object"
    lines = [
        "<!-- Generated by huminitive_env.identify.grasp_rig.grasp_rig_xml from GraspParams: the paper's",
        "     three-finger grasp (Table 5) in joint space. Do not edit: regenerate. -->",
        '<mujoco model="huminitive_grasp_rig">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{timestep_s:.6g}" integrator="Euler" gravity="0 0 {-g.gravity_m_s2:.9g}"/>',
        "  <worldbody>",
    ]
    for k, (jn, f) in enumerate(zip(PAD_JOINTS, g.fingers)):
        th = 2 * math.pi * k / 3 + math.pi / 2
        c, s = math.cos(th), math.sin(th)
        lines += [
            f'    <body name="finger_{jn[-1]}" pos="{0.05 * c:.6f} {0.05 * s:.6f} 0">',
            f'      <joint name="{jn}" type="slide" axis="{-c:.6f} {-s:.6f} 0" springref="0"'
            f' stiffness="{f.stiffness_n_per_m:.9g}" damping="{0.5 * f.damping_ns_per_m:.9g}"/>',
            f'      <geom type="box" size="0.005 0.005 0.02" mass="{f.mass_kg:.9g}" contype="0" conaffinity="0"/>',
            "    </body>",
        ]
    lines += [
        f'    <body name="{name}" pos="0 0 0">',
        f'      <joint name="{LIFT_JOINT}" type="slide" axis="0 0 1" damping="{0.5 * rf_total:.9g}"'
        f' solreffriction="{ref}" solimpfriction="{imp}"/>',
        f'      <geom type="cylinder" size="0.025 0.03" mass="{g.object_mass_kg:.9g}" contype="0" conaffinity="0"/>',
        "    </body>",
        "  </worldbody>",
        "  <tendon>",
    ]
    for jn, c in list(zip(PAD_JOINTS, [f.damping_ns_per_m for f in g.fingers])) + [(LIFT_JOINT, rf_total)]:
        lines.append(f'    <fixed name="damper_{jn}" damping="{0.5 * c:.9g}"><joint joint="{jn}" coef="1"/></fixed>')
    lines += [
        "  </tendon>",
        "  <actuator>",
    ]
    for jn in PAD_JOINTS:
        lines.append(f'    <motor name="grip_{jn[-1]}" joint="{jn}"/>')
    lines += [f'    <motor name="pull" joint="{LIFT_JOINT}"/>', "  </actuator>",
              '  <keyframe><key name="home" qpos="0 0 0 0"/></keyframe>', "</mujoco>", ""]
    return "\n".join(lines)


def write_grasp_rig(path: str | Path, grasp: GraspParams | None = None, obj: ObjectParams | None = None) -> Path:
    """Write :func:`grasp_rig_xml` to ``path`` (use it as ``--model path`` for a non-default grasp)."""
    from huminitive_env.atomic import write_text_atomic

    return write_text_atomic(path, grasp_rig_xml(grasp, obj))


def joint_damping(m, jid: int) -> float:
    """Total viscous damping of joint ``jid`` [N s/m]: its ``dof_damping`` plus that of fixed tendons
    wrapping only this joint (``coef^2`` times the tendon's damping)."""
    total = float(m.dof_damping[m.jnt_dofadr[jid]])
    for t in range(m.ntendon):
        adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
        if num == 1 and int(m.wrap_type[adr]) == int(mujoco.mjtWrap.mjWRAP_JOINT) and int(m.wrap_objid[adr]) == jid:
            total += float(m.tendon_damping[t]) * float(m.wrap_prm[adr]) ** 2
    return total


# ----------------------------------------------------------------------------- roles
def pad_joints(ctx) -> list[str]:
    """The identified joints that are finger pads: slide joints with a spring (``stiffness > 0``)."""
    cache = ctx.__dict__.setdefault("_grasp_roles", {})
    if "pads" not in cache:
        m = ctx.model
        cache["pads"] = [j for j, i in zip(ctx.joints, ctx.jids)
                         if int(m.jnt_type[i]) == _SLIDE and float(m.jnt_stiffness[i]) > 0]
    return cache["pads"]


def slide_joints(ctx) -> list[str]:
    """The identified slide joints that are not pads: the object's sliding direction(s)."""
    pads = set(pad_joints(ctx))
    m = ctx.model
    return [j for j, i in zip(ctx.joints, ctx.jids) if int(m.jnt_type[i]) == _SLIDE and j not in pads]


def is_grasp_model(ctx) -> bool:
    """True for a model with pads and an object slide joint (the rig, or a user's rig MJCF)."""
    return bool(pad_joints(ctx)) and bool(slide_joints(ctx))


def grasp_rig_model(contact: str = "none", grasp: GraspParams | None = None, obj: ObjectParams | None = None,
                    joints=None):
    """A :class:`~huminitive_env.identify.model.Model` of the rig.

    ``contact``: ``"none"`` (rigid body only), ``"paper"`` (``contact_friction`` with eq. 6's
    ``mu = FingerParams.friction_coeff * ObjectParams.pad_friction_scale`` and
    ``m = FingerParams.friction_exponent``, finger a's values) or ``"linear"`` (the same ``mu``,
    ``m = 1``: Coulomb-type friction proportional to the normal force). With ``grasp``/``obj``
    other than the defaults, the MJCF is written to a temporary file.
    """
    from huminitive_env.identify.effects_grasp import ContactFriction
    from huminitive_env.identify.model import Model

    if contact not in ("none", "paper", "linear"):
        raise ValueError(f"contact must be 'none', 'paper' or 'linear', got {contact!r}")
    g = grasp or GraspParams()
    if grasp is None and obj is None:
        model = Model(GRASP_RIG, joints=joints)
    else:
        import tempfile

        path = Path(tempfile.mkdtemp(prefix="huminitive_grasp_rig_")) / "grasp_rig.xml"
        model = Model(write_grasp_rig(path, g, obj), joints=joints)
    if contact != "none":
        f = g.fingers[0]
        mu = f.friction_coeff * (obj.pad_friction_scale if obj is not None else 1.0)
        model.add(ContactFriction(mu=mu, m=f.friction_exponent if contact == "paper" else 1.0))
    return model


# ----------------------------------------------------------------------------- contact phases
NO_CONTACT_FRAC = 0.05
"""No contact: the total pad normal force is below 5 % of its 95th percentile."""
SQUEEZE_RATE_FRAC_PER_S = 1.0
"""Squeezing / releasing: the total pad force, averaged over 0.2 s, changes faster than 1 x its 95th
percentile per second."""
SQUEEZE_WINDOW_S = 0.2


def normal_forces(b) -> np.ndarray:
    """Pad normal forces ``N_i = A(u_i) - M_i qdd_i`` [N] along the bundle's samples, ``(n, n_pads)``.

    The force the finger drive passes on to the object (drive force minus the finger's own
    inertia force): it does not depend on the pad's ``Ks``/``Rd``, so a pad stiffness error does
    not bias the contact friction. Clipped at 0 (a pad cannot pull).
    """
    key = "grasp_normal_forces"
    if key not in b._cache:
        ctx = b.ctx
        pads = pad_joints(ctx)
        i = ctx.joint_index(pads)
        mass = np.array([ctx.inertia_diag[j] for j in pads])
        b._cache[key] = np.maximum(b.u_applied[:, i] - mass * b.qdd[:, i], 0.0)
    return b._cache[key]


def contact_phases(b) -> list[tuple[str, np.ndarray]]:
    """The "gripper contact phases" region family over the bundle's samples (``[]`` without pads).

    Mutually exclusive, in this order: no contact; squeezing or releasing; holding with the
    object stuck (``|v| < 0.02 m/s``, the residual's stiction speed); sliding.
    """
    from huminitive_env.identify.effects import STICK_VELOCITY_RAD_S

    ctx = b.ctx
    if not is_grasp_model(ctx):
        return []
    n_tot = normal_forces(b).sum(axis=1)
    ref = float(np.quantile(n_tot[b.valid], 0.95)) if b.valid.any() else float(np.max(n_tot))
    if ref <= 0:
        return []
    from scipy.ndimage import uniform_filter1d

    # the grip's slow change: the force averaged over SQUEEZE_WINDOW_S (one period of make-data's dither)
    slow = uniform_filter1d(n_tot, max(1, int(round(SQUEEZE_WINDOW_S / b.dt))), mode="nearest")
    rate = np.abs(np.gradient(slow, b.dt))
    obj = ctx.joint_index(slide_joints(ctx))
    speed = np.max(np.abs(b.qd[:, obj]), axis=1)
    none = n_tot < NO_CONTACT_FRAC * ref
    squeeze = ~none & (rate > SQUEEZE_RATE_FRAC_PER_S * ref)
    stuck = ~none & ~squeeze & (speed < STICK_VELOCITY_RAD_S)
    sliding = ~none & ~squeeze & ~stuck
    return [
        (f"gripper contact phase 'no contact' (pad forces < {100 * NO_CONTACT_FRAC:g} % of {ref:.3g} N)", none),
        (f"gripper contact phase 'squeezing/releasing' (pad force changing > {SQUEEZE_RATE_FRAC_PER_S * ref:.3g} N/s)",
         squeeze),
        (f"gripper contact phase 'holding, object stuck' (|v| < {STICK_VELOCITY_RAD_S:g} m/s)", stuck),
        (f"gripper contact phase 'sliding' (object moving at >= {STICK_VELOCITY_RAD_S:g} m/s under load)", sliding),
    ]
