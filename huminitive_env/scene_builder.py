"""Composes the pick-place model from separate assets: arm scene + gripper + object(s).

Like dm_control's entities: the arm (``assets/pickplace/scene.xml``, which includes the arm),
the gripper (``assets/huminitive_gripper/gripper.xml``) attached at the hand's
``gripper_mount`` site, and each object (``assets/objects/<name>.xml``) attached to the
world. Pads touch objects through explicit contact pairs whose friction
:class:`huminitive_env.gripper.SoftGripper` rewrites every step (eq. 6); their solver
parameters are read from the object's own geom, so the object's MJCF stays the one source of
its contact stiffness.
"""

from __future__ import annotations

from typing import Sequence

import mujoco

from huminitive_env.assets_path import assets_dir
from huminitive_env.params import FingerParams, ObjectParams, RollerParams

__all__ = ["GRIPPER_PREFIX", "object_prefix", "build_pickplace_spec", "direct_solref", "set_compliant_contacts",
           "DRIVEN_ROLLERS", "PIVOT_FINGER", "add_rolling_fingertips"]

GRIPPER_PREFIX = "gripper/"
N_FINGERS = 3
DRIVEN_ROLLERS = (1, 2)
"""Fingers with a driven fingertip roller (paper section 3: two of the three fingers rotate).
The third finger keeps its plain pad: the pivot the object turns about (see
:func:`add_rolling_fingertips`)."""
PIVOT_FINGER = 3
"""The finger whose radial line is the grasp axis of the in-grasp rotation."""


def object_prefix(name: str) -> str:
    return f"{name}/"


def direct_solref(stiffness_n_per_m: float, damping_ratio: float, inv_mass_per_kg: float, impedance: float) -> list[float]:
    """MuJoCo direct-form ``solref = (-s, -c)`` giving a contact of static stiffness ``K`` [N/m].

    With constant impedance ``d``, MuJoCo's constraint-space dynamics are approximately
    ``r'' + c r' + s r = (1 - d) a_u`` (XML reference, "solref" direct format), ``a_u = F A`` the
    unconstrained acceleration and ``A`` the contact's inverse mass (the two bodies'
    ``body_invweight0``, summed). At rest ``r = (1 - d) A F / s``, so ``K = s / ((1 - d) A)``.
    Inverting: ``s = K (1 - d) A``, and ``c = 2 zeta sqrt(s)`` damps the penetration dynamics
    with ratio ``zeta``.
    """
    if not (stiffness_n_per_m > 0 and inv_mass_per_kg > 0 and 0 < impedance < 1 and damping_ratio >= 0):
        raise ValueError("direct_solref needs stiffness > 0, inverse mass > 0, 0 < impedance < 1, damping_ratio >= 0")
    s = stiffness_n_per_m * (1.0 - impedance) * inv_mass_per_kg
    return [-s, -2.0 * damping_ratio * s**0.5]


def set_compliant_contacts(model: mujoco.MjModel, object_params: dict[str, ObjectParams]) -> None:
    """Give every contact of a compliant object (``contact_stiffness_n_per_m``) that stiffness.

    Floor contacts use the object geom's solref (its ``priority`` makes it win), pad contacts the
    pad pairs' solref; each is computed by :func:`direct_solref` from the compiled model's
    inverse weights of the two bodies in contact.
    """
    for name, op in object_params.items():
        if op.contact_stiffness_n_per_m is None:
            continue
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{object_prefix(name)}object")
        if gid < 0:
            continue
        inv_obj = float(model.body_invweight0[model.geom_bodyid[gid], 0])
        model.geom_solref[gid] = direct_solref(op.contact_stiffness_n_per_m, op.contact_damping_ratio, inv_obj,
                                               float(model.geom_solimp[gid, 0]))
        for p in range(model.npair):
            if gid not in (model.pair_geom1[p], model.pair_geom2[p]):
                continue
            other = model.pair_geom1[p] if model.pair_geom2[p] == gid else model.pair_geom2[p]
            inv = inv_obj + float(model.body_invweight0[model.geom_bodyid[other], 0])
            model.pair_solref[p] = direct_solref(op.contact_stiffness_n_per_m, op.contact_damping_ratio, inv,
                                                 float(model.pair_solimp[p, 0]))


def add_rolling_fingertips(gripper: mujoco.MjSpec, rollers: RollerParams) -> None:
    """Give fingers :data:`DRIVEN_ROLLERS` of the gripper spec (unprefixed names) a driven
    fingertip roller (in place).

    Geometry: the grasp axis G is the radial line of the pivot finger (:data:`PIVOT_FINGER`)
    through the grasp centre. The other two fingers sit at +-60 deg from -G, so their contact
    points move along the approach axis when the object turns about G, in opposite senses.
    Each of them gets a roller (``assets/huminitive_gripper/rolling_fingertip.xml``) in its pad
    body, on a hinge ``roller_i`` along the pad's tangential (18 mm) direction, which moves the
    roller's contact line along the approach axis; the hinge of finger 2 points the other way,
    so one rate command makes both rollers push the object round G the same way. The two
    roller forces are equal and opposite along the approach axis: a pure couple about G, no
    net force on the object. The pivot finger's pad holds passively: G passes through its
    contact, where the object only twists about the contact normal.

    The roller's innermost line lies on the pad box's inner face (the grasp geometry of the
    plain pad is kept); the pad box keeps the pad's mass minus the roller's, so the pad slides
    move the same mass. Each roller has a rate-commanded position servo ``roll_i`` (MuJoCo
    ``intvelocity``; ``rollers``: gains, rate range, torque limit), and the pad's touch sensor
    ``pad_i_touch`` is re-pointed to the roller's site. The contact pairs are made by
    :func:`build_pickplace_spec`, on ``roller_i``.
    """
    path = assets_dir() / "huminitive_gripper" / "rolling_fingertip.xml"
    for i in DRIVEN_ROLLERS:
        template = mujoco.MjSpec.from_file(str(path))
        body = template.body("roller")
        geom = body.first_geom()
        radius_m = float(geom.size[0])
        pad_geom = gripper.geom(f"pad_{i}")
        if not geom.mass < pad_geom.mass:
            raise ValueError(f"roller mass {geom.mass} kg must be below the pad's {pad_geom.mass} kg")
        pad_geom.mass = pad_geom.mass - geom.mass
        # Pad-local -x points at the approach axis: the pad's inner face is at x = -half width.
        # The template's hinge (+z) is turned onto the pad's +y (finger 1) or -y (finger 2).
        sign = 1.0 if i == DRIVEN_ROLLERS[0] else -1.0
        half = 0.5 ** 0.5
        frame = gripper.body(f"pad_{i}").add_frame(pos=[-float(pad_geom.size[0]) + radius_m, 0.0, 0.0],
                                                   quat=[half, -sign * half, 0.0, 0.0])
        frame.attach_body(body, f"tip_{i}/", "")
        for kind in ("body", "joint", "geom", "site"):  # roller_i, like the pad's own pad_i names
            getattr(gripper, kind)(f"tip_{i}/roller").name = f"roller_{i}"
        gripper.sensor(f"pad_{i}_touch").objname = f"roller_{i}"
        act = gripper.add_actuator(name=f"roll_{i}", target=f"roller_{i}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_intvelocity(kp=rollers.position_gain_nm_per_rad, kv=rollers.damping_nms_per_rad)
        act.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE  # the roller turns without end
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-rollers.max_rate_rad_s, rollers.max_rate_rad_s]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-rollers.torque_limit_nm, rollers.torque_limit_nm]


def build_pickplace_spec(objects: Sequence[str] = ("egg",),
                         fingers: Sequence[FingerParams] | None = None,
                         rolling_fingertips: bool | RollerParams = False) -> mujoco.MjSpec:
    """The task's MjSpec: arm, gripper (finger masses from ``fingers``), objects, pad pairs.

    ``rolling_fingertips``: False (default) builds the plain gripper of Huminitive-PickPlace-v0;
    True (default :class:`RollerParams`) or a :class:`RollerParams` adds the in-grasp rotation
    variant (:func:`add_rolling_fingertips`), whose pads touch objects through their rollers.

    Compliant objects get their contact stiffness after compilation, from the compiled
    model's inverse weights: call :func:`set_compliant_contacts` on the compiled model.
    """
    fingers = tuple(fingers) if fingers is not None else (FingerParams(),) * N_FINGERS
    if len(fingers) != N_FINGERS:
        raise ValueError(f"need {N_FINGERS} FingerParams, got {len(fingers)}")
    if rolling_fingertips is True:
        rolling_fingertips = RollerParams()
    elif rolling_fingertips is not False and not isinstance(rolling_fingertips, RollerParams):
        raise ValueError(f"rolling_fingertips must be a bool or RollerParams, got {rolling_fingertips!r}")
    root = assets_dir()
    spec = mujoco.MjSpec.from_file(str(root / "pickplace" / "scene.xml"))
    gripper = mujoco.MjSpec.from_file(str(root / "huminitive_gripper" / "gripper.xml"))
    for i, f in enumerate(fingers, start=1):
        gripper.geom(f"finger_{i}").mass = f.mass_kg  # Mf (FingerParams is its only source)
    contact_geom = {i: "pad" for i in range(1, N_FINGERS + 1)}
    if rolling_fingertips:
        add_rolling_fingertips(gripper, rolling_fingertips)
        contact_geom.update({i: "roller" for i in DRIVEN_ROLLERS})
    spec.attach(gripper, site=spec.site("gripper_mount"), prefix=GRIPPER_PREFIX)
    for name in objects:
        path = root / "objects" / f"{name}.xml"
        if not path.is_file():
            raise ValueError(f"unknown object {name!r}: no {path.name} in assets/objects")
        obj = mujoco.MjSpec.from_file(str(path))
        frame = spec.worldbody.add_frame()
        frame.attach_body(obj.body("object"), object_prefix(name), "")
        geom = spec.geom(f"{object_prefix(name)}object")
        pair_solref = list(geom.solref)
        for i in range(1, N_FINGERS + 1):
            spec.add_pair(
                name=f"pad_{i}_{name}",
                geomname1=f"{GRIPPER_PREFIX}{contact_geom[i]}_{i}",
                geomname2=geom.name,
                # A roller's narrow contact line has no torsional friction (condim 3); the flat pad's
                # patch does (condim 4).
                condim=4 if contact_geom[i] == "pad" else 3,
                friction=[1.0, 1.0, 0.005, 0.0001, 0.0001],  # tangential part rewritten every step
                solref=pair_solref,
                solimp=list(geom.solimp),
            )
    return spec
