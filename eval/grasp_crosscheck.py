"""Cross-check of the Fig. 6 bond graph against the MuJoCo soft gripper (issue 5, last item).

One protocol, run in both models with the same FingerParams (Ks, Rd, Rf, Mf, mu, m), object
mass and grip force (docs/grasp_crosscheck.md gives the reasoning and the numbers):

1. **Settled grip, no weight.** MuJoCo: gravity off; the arm is teleported to a fixed pose
   with the hand pointing down (``DHTable.inverse(p, -pi/2)``) and held by its PID; the object
   is put at rest on the grasp centre, mid-air; the gripper closes with ``set_grip(F)`` and
   settles for ``close_s``. Bond graph: the initial state is that settled grip (pad
   compression ``q_Ks = F/Ks``, everything else at rest), so the normal chain starts in
   equilibrium with ``N = F``.
2. **Weight step at t = 0.** Only the object's weight ``Mo g`` is switched on (MuJoCo: as
   ``qfrc_applied`` on the object's free joint, so the arm is not jolted by its own weight;
   bond graph: its ``Se = -Mo g``, which is on from t = 0).
3. **Measure** the object's vertical displacement *relative to the gripper* (MuJoCo: object
   centre minus ``gripper/grasp_center``; bond graph: the hand is ground) and its velocity,
   the interface slip (object relative to the pad surface), and the bond graph's own
   :func:`~huminitive_env.bondgraph.metrics.axis_metrics` (2 % settling band) on both traces.

Model variants (see the docs for why each exists):

* bond graph ``"iso"``: the graph as shipped, isotropic pad (shear branch Ksz = Ks, Rdz = Rd);
* bond graph ``"rigid"``: the twin of a MuJoCo pad without shear compliance: Ksz = 1000 Ks,
  and Rdz set for critical damping of the object on it;
* MuJoCo ``noslip_iterations``: the scene's own value ("as shipped"), 0 (MuJoCo's soft friction
  alone: a stuck contact creeps at -R f / B, see :func:`soft_friction_creep`) or 10 (the no-slip
  post-solver: a stuck contact does not creep);
* MuJoCo ``fresh_rf``: the Rf force from the current velocities instead of the one-step-old
  ``data.cvel`` the shipped SoftGripper and C kernel read (a prototype fix, Python path);
* MuJoCo ``pad_shear``: None keeps the gripper as shipped; True gives each pad a slide joint
  ``pad_shear_i`` along the approach axis with stiffness Ks and damping Rd -- the bond graph's
  shear branch -- using the asset's own joint if it has one, else adding it (a prototype);
  False makes the pads rigid in shear (the asset's joints are moved to inert dummy bodies).
  Both are built by wrapping ``build_pickplace_spec`` at run time; no file is edited.

Run ``PYTHONPATH=. python eval/grasp_crosscheck.py [CASE ...]`` for the comparison table,
``--dt-study`` for the settling-time budget (pad inertia, time step), ``--rf-scan`` for the
stability of the explicit Rf force on a pad shear joint and ``--hold-study`` for the creep of a
held object under full gravity vs the no-slip iterations.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import time
import types
from dataclasses import dataclass, field

import mujoco
import numpy as np

from huminitive_env.assets_path import assets_dir
from huminitive_env.bondgraph import GraspModel, GraspRun, StateEquations, build_grasp_graph, simulate
from huminitive_env.bondgraph.metrics import AxisMetrics, axis_metrics
from huminitive_env.bondgraph.simulate import default_time_grid
from huminitive_env.gripper import N_FLOOR_N
from huminitive_env.kinematics import DHTable
from huminitive_env.params import OBJECTS, FingerParams, GraspParams
import huminitive_env.pickplace_sim as _pps
from huminitive_env.pickplace_sim import PickPlaceSim
from huminitive_env.scene_builder import GRIPPER_PREFIX

__all__ = ["Case", "Trace", "mujoco_run", "bondgraph_run", "RIGID_SHEAR_SCALE", "HOLD_POINT", "CASES",
           "soft_friction_creep", "main"]

G = 9.81
HOLD_POINT = np.array([0.40, 0.0, 0.20])
"""Where the grasp centre is held [m, world]: mid-air, 17 cm above the floor for the tomato."""
RIGID_SHEAR_SCALE = 1000.0
"""Ksz / Ks of the bond graph's shear-rigid twin of the MuJoCo pad."""


@dataclass(frozen=True)
class Case:
    """One cross-check scenario (SI units)."""

    name: str
    finger: FingerParams = field(default_factory=FingerParams)
    obj: str = "tomato"
    grip_force_n: float = 1.0
    t_end_s: float = 0.5
    close_s: float = 0.8

    @property
    def friction_scale(self) -> float:
        return OBJECTS[self.obj].pad_friction_scale

    @property
    def mu_surface(self) -> float:
        """The mu of eq. 6 on this object's surface: FingerParams.mu x ObjectParams.pad_friction_scale."""
        return self.finger.friction_coeff * self.friction_scale

    def dry_bound_n(self, linearised: bool = False) -> float:
        """Dry friction bound per pad at N = F [N]: mu s F^m, or MuJoCo's linearised law below N_FLOOR_N."""
        f, m = self.grip_force_n, self.finger.friction_exponent
        if linearised:
            return self.mu_surface * f * max(f, N_FLOOR_N) ** (m - 1.0)
        return self.mu_surface * f**m


CASES = {
    # paper's pad friction (mu = 1, m = 0.3), tomato s = 0.7: bound 0.70 N > weight share 0.33 N -> holds
    "stick": Case("stick", FingerParams(), t_end_s=0.5),
    # slippery pad: bound 0.3*0.7 = 0.21 N < 0.327 N -> slides at (0.327-0.21)/Rf = 23 mm/s
    "slip": Case("slip", FingerParams(friction_coeff=0.3), t_end_s=0.3),
    # the same with a larger Rf (the interface damper sets the slip speed: 5.8 mm/s)
    "slip_rf20": Case("slip_rf20", FingerParams(friction_coeff=0.3, interface_damping_ns_per_m=20.0), t_end_s=0.5),
    # the egg (60 g, stiff shell contact, s = 1.25), standing upright: bound 0.125 N < 0.196 N
    "slip_egg": Case("slip_egg", FingerParams(friction_coeff=0.1), obj="egg", t_end_s=0.3),
    # grip below eq. 6's 0.5 N linearisation floor: MuJoCo's bound is (0.3/0.5)^0.7 = 0.70 x the power law
    "slip_lowgrip": Case("slip_lowgrip", FingerParams(friction_coeff=0.3), grip_force_n=0.3, t_end_s=0.15),
}


@dataclass
class Trace:
    """One run of the protocol (SI; t = 0 at the weight step, the first sample is t = 0)."""

    label: str
    t: np.ndarray
    sag: np.ndarray
    """Object displacement along world z relative to the gripper [m] (negative: down)."""
    sag_velocity: np.ndarray
    """Its rate [m/s]."""
    slip: np.ndarray
    """Object displacement relative to the pad surfaces (mean of the three pads) [m]."""
    normal_force: np.ndarray
    """Pad normal forces (n, 3) [N]."""
    info: dict = field(default_factory=dict)

    def metrics(self) -> AxisMetrics:
        """The bond graph's Table 5 measures (metrics.axis_metrics) of the sag trace."""
        return axis_metrics(self.t, self.sag_velocity, self.sag)

    def at(self, t: float, what: str = "sag") -> float:
        return float(np.interp(t, self.t, getattr(self, what)))

    def final_velocity(self, window_s: float = 0.05) -> float:
        """Mean sag velocity over the last ``window_s`` [m/s]."""
        sel = self.t >= self.t[-1] - window_s
        return float(np.mean(self.sag_velocity[sel]))


# --------------------------------------------------------------------------------------- MuJoCo
def _shear_joint_name(i: int) -> str:
    return f"{GRIPPER_PREFIX}pad_shear_{i}"


def native_pad_shear() -> bool:
    """True if the gripper asset itself has the pad shear joints ``pad_shear_1..3``."""
    spec = mujoco.MjSpec.from_file(str(assets_dir() / "huminitive_gripper" / "gripper.xml"))
    return all(spec.joint(f"pad_shear_{i}") is not None for i in (1, 2, 3))


@contextlib.contextmanager
def _pad_shear_spec(pad_shear: bool):
    """Within the block, PickPlaceSim builds pads with (True) or without (False) shear joints.

    True, on an asset without them (a prototype, nothing edited): each ``gripper/pad_i`` body
    gets a slide joint ``gripper/pad_shear_i`` along the gripper's approach axis (the pad body's
    z) with the pad slide's armature; SoftGripper writes Ks and Rd into it if it knows the
    joint, else they are set here from FingerParams.

    False, on an asset with them: the pad is made rigid in shear. The joint is removed from the
    pad body and a joint of the same name is put on an inert dummy body (10.5 g, no geoms, on the
    finger) so that SoftGripper still finds it; with gravity off (the protocol) and no coupling
    to anything that moves along it, the dummy stays at rest.
    """
    orig = _pps.build_pickplace_spec

    def patched(objects, fingers, **kwargs):
        spec = orig(objects, fingers, **kwargs)
        for i, f in enumerate(fingers, start=1):
            name = _shear_joint_name(i)
            pad = spec.body(f"{GRIPPER_PREFIX}pad_{i}")
            joint = spec.joint(name)
            if pad_shear and joint is None:
                pad.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0],
                              stiffness=f.stiffness_n_per_m, damping=f.damping_ns_per_m, armature=0.0005)
            elif not pad_shear and joint is not None:
                spec.delete(joint)
                dummy = pad.parent.add_body(name=f"{GRIPPER_PREFIX}shear_dummy_{i}", pos=pad.pos, mass=0.0105,
                                            inertia=[1e-6, 1e-6, 1e-6])
                dummy.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0], armature=0.0005)
        return spec

    _pps.build_pickplace_spec = patched
    try:
        yield
    finally:
        _pps.build_pickplace_spec = orig


def _shear_joints(model: mujoco.MjModel) -> np.ndarray:
    """Ids of the pad shear joints that act on the pads (empty if the pads are rigid in shear)."""
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, _shear_joint_name(i)) for i in (1, 2, 3)]
    if min(ids) < 0:
        return np.zeros(0, dtype=int)
    pads = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{GRIPPER_PREFIX}pad_{i}") for i in (1, 2, 3)]
    if any(int(model.jnt_bodyid[j]) != b for j, b in zip(ids, pads)):
        return np.zeros(0, dtype=int)
    return np.array(ids)


def _build_sim(case: Case, pad_shear: bool | None, compiled: bool | None = None) -> PickPlaceSim:
    """The environment's sim for ``case``; ``pad_shear``: None as shipped, True with pad shear
    joints (the asset's or the prototype's), False rigid in shear (see :func:`_pad_shear_spec`)."""
    fingers = (case.finger,) * 3
    ctx = contextlib.nullcontext() if pad_shear is None else _pad_shear_spec(pad_shear)
    with ctx:
        sim = PickPlaceSim(objects=(case.obj,), fingers=fingers, compiled=compiled)
    joints = _shear_joints(sim.model)
    if joints.size:  # as SoftGripper.apply_params does, in case it does not know these joints
        sim.model.jnt_stiffness[joints] = [f.stiffness_n_per_m for f in fingers]
        sim.model.dof_damping[sim.model.jnt_dofadr[joints]] = [f.damping_ns_per_m for f in fingers]
    return sim


def _fresh_interface_damping(self, data: mujoco.MjData, name: str) -> None:
    """SoftGripper's Rf force from the *current* velocities (prototype of a fix).

    The shipped ``SoftGripper._apply_interface_damping`` (and the C kernel) read body
    velocities with ``mj_objectVelocity``, i.e. from ``data.cvel``, which ``mj_step`` computed
    before it integrated: the force lags the velocity by one step. Here the velocity is
    ``J(q) qvel`` with the current ``qvel`` (mj_jacBodyCom; J from the last kinematics pass).
    """
    m = self.model
    ob = self.object_bodies[name]
    touching = data.sensordata[self.touch_adr] > 0.0
    new = np.zeros((4, 3))  # rows: object, pad 1..3 [N]
    if touching.any():
        jac = np.zeros((3, m.nv))
        mujoco.mj_jacBodyCom(m, data, jac, None, ob)
        v_obj = jac @ data.qvel
        for k in np.flatnonzero(touching):
            mujoco.mj_jacBodyCom(m, data, jac, None, int(self.pad_bodies[k]))
            normal = data.site_xmat[self.pad_sites[k]].reshape(3, 3)[:, 0]
            v = v_obj - jac @ data.qvel
            f = -self._rf[k] * (v - normal * (normal @ v))
            new[0] += f
            new[1 + k] = -f
    applied = getattr(self, "rf_applied", None)
    if applied is None:  # older SoftGripper: it owns xfrc_applied of these bodies
        data.xfrc_applied[ob, :3] = new[0]
        data.xfrc_applied[self.pad_bodies, :3] = new[1:]
    else:  # newer SoftGripper: add the change only (user forces in xfrc_applied are kept)
        data.xfrc_applied[ob, :3] += new[0] - applied[0]
        data.xfrc_applied[self.pad_bodies, :3] += new[1:] - applied[1:]
        applied[:] = new


def mujoco_run(case: Case, noslip_iterations: int | None = None, pad_shear: bool | None = None, label: str | None = None,
               timestep_s: float | None = None, fresh_rf: bool = False) -> Trace:
    """The protocol in the MuJoCo environment (see the module docstring).

    ``noslip_iterations``: None keeps the scene's own ``<option noslip_iterations>``; a number
    overrides it (0: MuJoCo's soft friction alone). ``pad_shear``: see :func:`_build_sim`.
    ``timestep_s`` overrides the model's 2 ms step (convergence checks); ``fresh_rf`` runs the
    Python path with the Rf force computed from the current velocities (prototype of a fix,
    see :func:`_fresh_interface_damping`).
    """
    sim = _build_sim(case, pad_shear, compiled=False if fresh_rf else None)
    m, d = sim.model, sim.data
    if timestep_s is not None:
        m.opt.timestep = float(timestep_s)
    if fresh_rf:
        sim.gripper._apply_interface_damping = types.MethodType(_fresh_interface_damping, sim.gripper)
    m.opt.gravity[:] = 0.0
    if noslip_iterations is not None:
        m.opt.noslip_iterations = int(noslip_iterations)
    dh = DHTable.from_model(m, site=f"{GRIPPER_PREFIX}grasp_center")
    sim.reset(arm_qpos=dh.inverse(HOLD_POINT, -math.pi / 2))
    site, ob = sim.gripper.grasp_site, sim.object_body
    qa, va = sim.object_qadr, sim.object_dofadr
    d.qpos[qa:qa + 3] = d.site_xpos[site]
    # the egg's long axis (its body x) vertical: a round 43 mm cross-section between the pads
    d.qpos[qa + 3:qa + 7] = [math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0] if case.obj == "egg" else [1, 0, 0, 0]
    d.qvel[va:va + 6] = 0.0
    mujoco.mj_forward(m, d)
    sim.gripper.set_grip(d, case.grip_force_n)
    sim.step(int(round(case.close_s / m.opt.timestep)))
    n_settled = sim.gripper.pad_normal_forces(d)
    defl_settled = sim.gripper.pad_deflections(d)
    v_settled = float(np.linalg.norm(d.qvel[va:va + 3]))
    joints = _shear_joints(m)
    shear_free = bool(joints.size)
    shear_q = m.jnt_qposadr[joints] if joints.size else None
    mo = float(m.body_subtreemass[ob])
    pads = sim.gripper.pad_bodies
    vel = np.empty(6)

    def sample():
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, site, vel, 0)
        vz_site = vel[5]
        z_site = d.site_xpos[site, 2]
        return (d.xpos[ob, 2] - z_site, d.qvel[va + 2] - vz_site, float(np.mean(d.xpos[ob, 2] - d.xpos[pads, 2])),
                sim.gripper.pad_normal_forces(d))

    n = int(round(case.t_end_s / m.opt.timestep))
    t = np.empty(n + 1)
    sag, vz, slip = np.empty(n + 1), np.empty(n + 1), np.empty(n + 1)
    nf = np.empty((n + 1, 3))
    t0 = d.time
    site0 = d.site_xpos[site].copy()
    sag[0], vz[0], slip[0], nf[0] = sample()
    t[0] = 0.0
    shear = []
    d.qfrc_applied[va + 2] = -mo * G  # the weight step
    for k in range(1, n + 1):
        sim.step(1)
        t[k] = d.time - t0
        sag[k], vz[k], slip[k], nf[k] = sample()
        if shear_q is not None:
            shear.append(d.qpos[shear_q].copy())
    info = {"object_mass_kg": mo, "settled_normal_force_n": n_settled, "settled_object_speed_m_s": v_settled,
            "pad_deflection_m": defl_settled, "hand_motion_m": d.site_xpos[site] - site0,
            "noslip_iterations": int(m.opt.noslip_iterations), "pad_shear": shear_free,
            "pair_friction": m.pair_friction[sim.gripper._pairs[case.obj], 0].copy(),
            "timestep_s": float(m.opt.timestep)}
    if shear:
        info["pad_shear_q_m"] = np.array(shear)
    sag -= sag[0]
    slip -= slip[0]
    label = label or (f"MuJoCo{' pad shear' if shear_free else ' rigid pad'}{' fresh-v Rf' if fresh_rf else ''}"
                      f" noslip={m.opt.noslip_iterations}")
    return Trace(label, t, sag, vz, slip, nf, info)


def soft_friction_creep(case: Case, steps: int = 100) -> dict:
    """Predicted vs measured creep of the stuck pad contacts in stock MuJoCo (noslip off).

    MuJoCo's friction rows have no position term, so their reference acceleration is
    ``a_ref = -B v`` (B from solref), and a soft row that carries force ``f`` while the object
    does not accelerate satisfies ``a = a_ref - R f = 0``: it slides at ``v = -R f / B``
    (R the row's regulariser ``efc_R``). Returns both for the most vertical friction row of
    each pad contact, with the no-slip post-solver off (it removes exactly this creep).
    """
    sim = _build_sim(case, pad_shear=False)
    m, d = sim.model, sim.data
    m.opt.gravity[:] = 0.0
    m.opt.noslip_iterations = 0  # MuJoCo's soft friction alone
    dh = DHTable.from_model(m, site=f"{GRIPPER_PREFIX}grasp_center")
    sim.reset(arm_qpos=dh.inverse(HOLD_POINT, -math.pi / 2))
    site, ob, qa, va = sim.gripper.grasp_site, sim.object_body, sim.object_qadr, sim.object_dofadr
    d.qpos[qa:qa + 3] = d.site_xpos[site]
    d.qvel[va:va + 6] = 0.0
    mujoco.mj_forward(m, d)
    sim.gripper.set_grip(d, case.grip_force_n)
    sim.step(int(round(case.close_s / m.opt.timestep)))
    d.qfrc_applied[va + 2] = -float(m.body_subtreemass[ob]) * G
    sim.step(steps)
    mujoco.mj_forward(m, d)
    g = sim.gripper.object_geoms[case.obj]
    pred, meas, forces = [], [], []
    for c in range(d.ncon):
        con = d.contact[c]
        if g not in (con.geom[0], con.geom[1]) or con.efc_address < 0:
            continue
        if int(m.geom_bodyid[con.geom[0]]) not in sim.gripper.pad_bodies and \
                int(m.geom_bodyid[con.geom[1]]) not in sim.gripper.pad_bodies:
            continue
        frame = con.frame.reshape(3, 3)
        j = 1 + int(np.argmax(np.abs(frame[1:3, 2])))  # tangent row closest to vertical
        row = con.efc_address + j
        r, b = d.efc_R[row], d.efc_KBIP[row, 1]
        f = d.efc_force[row]
        pred.append(-r * f / b)
        meas.append(d.efc_vel[row])
        forces.append(f)
    return {"predicted_m_s": np.array(pred), "measured_m_s": np.array(meas), "row_force_n": np.array(forces)}


# ----------------------------------------------------------------------------------- bond graph
def bondgraph_run(case: Case, mo: float, variant: str = "iso", linearised: bool = False,
                  label: str | None = None) -> Trace:
    """The protocol in the Fig. 6 bond graph.

    ``variant``: ``"iso"`` (as shipped, Ksz = Ks, Rdz = Rd) or ``"rigid"`` (Ksz = 1000 Ks,
    Rdz for critical damping of ``mo`` on the three shear springs). ``linearised``: use
    MuJoCo's eq. 6 below the 0.5 N floor (mu chosen so the bound at N = F equals MuJoCo's).
    """
    f = case.finger
    mu = case.mu_surface
    if linearised:
        mu = case.dry_bound_n(linearised=True) / case.grip_force_n ** f.friction_exponent
    fb = dataclasses.replace(f, friction_coeff=mu)
    params = GraspParams.uniform(fb, object_mass_kg=mo, grip_force_n=case.grip_force_n, gravity_m_s2=G)
    if variant == "iso":
        model = GraspModel()
    elif variant == "rigid":
        ksz = f.stiffness_n_per_m * RIGID_SHEAR_SCALE
        rdz = 2.0 * math.sqrt(3.0 * ksz * mo) / 3.0
        model = GraspModel(shear_stiffness_scale=RIGID_SHEAR_SCALE, shear_damping_scale=rdz / f.damping_ns_per_m)
    else:
        raise ValueError(f"variant must be 'iso' or 'rigid', got {variant!r}")
    eqs = StateEquations(build_grasp_graph(params, model))
    x0 = np.zeros(eqs.n_states)
    for i in (1, 2, 3):
        x0[eqs.state_names.index(f"Ks{i}")] = case.grip_force_n / f.stiffness_n_per_m  # settled grip, N = F
    grid = np.unique(np.concatenate([default_time_grid(case.t_end_s), np.arange(0.0, case.t_end_s, 5e-4)]))
    tr = simulate(eqs, case.t_end_s, x0=x0, t_eval=grid)
    run = GraspRun(params=params, model=model, trajectory=tr)
    info = {"energy_relative_residual": run.energy_balance()["relative_residual"], "mu_bg": mu,
            "shear_q_m": np.stack([tr.x[:, eqs.state_names.index(f'Ksz{i}')] for i in (1, 2, 3)], axis=1)}
    label = label or f"bond graph {variant}{' linearised' if linearised else ''}"
    return Trace(label, run.t, run.displacement[:, 2], run.velocity[:, 2], run.slip.mean(axis=1),
                 run.normal_force, info)


# ----------------------------------------------------------------------------------------- table
def _row(tr: Trace, t_probe: float) -> str:
    mt = tr.metrics()
    steady = "creeps" if not mt.at_rest else f"{mt.steady_displacement_m * 1e3:9.4f}"
    ts = "   nan" if not math.isfinite(mt.settling_time_s) else f"{mt.settling_time_s * 1e3:6.1f}"
    return (f"  {tr.label:<40} {tr.at(t_probe) * 1e3:9.4f} {tr.at(t_probe, 'slip') * 1e3:9.4f} "
            f"{tr.final_velocity() * 1e3:9.4f} {mt.peak_velocity_m_s * 1e3:9.3f} {ts}  {steady:>9}")


def compare(case: Case) -> dict[str, Trace]:
    """All model variants of one case, by key."""
    out = {"mj": mujoco_run(case)}
    out["mj"].label = (f"MuJoCo as shipped ({'pad shear' if out['mj'].info['pad_shear'] else 'rigid pad'}, "
                       f"noslip={out['mj'].info['noslip_iterations']})")
    mo = out["mj"].info["object_mass_kg"]
    out["bg_iso"] = bondgraph_run(case, mo, "iso")
    out["bg_rigid"] = bondgraph_run(case, mo, "rigid")
    if case.grip_force_n < N_FLOOR_N:
        out["bg_rigid_lin"] = bondgraph_run(case, mo, "rigid", linearised=True)
    out["mj_rigid"] = mujoco_run(case, pad_shear=False)
    out["mj_soft"] = mujoco_run(case, pad_shear=False, noslip_iterations=0)
    out["mj_noslip"] = mujoco_run(case, pad_shear=False, noslip_iterations=10)
    out["mj_fresh"] = mujoco_run(case, pad_shear=False, fresh_rf=True)
    out["mj_shear"] = mujoco_run(case, pad_shear=True, noslip_iterations=10)
    out["mj_fixed"] = mujoco_run(case, pad_shear=True, noslip_iterations=10, fresh_rf=True)
    return out


ORDER = ("bg_iso", "bg_rigid", "bg_rigid_lin", "mj", "mj_rigid", "mj_soft", "mj_noslip", "mj_fresh", "mj_shear",
         "mj_fixed")


def _linear_sag_settling(mass_kg: float, ks: float, rd: float, weight_n: float, t_end: float = 0.5) -> AxisMetrics:
    """axis_metrics of  M z'' + 3 Rd z' + 3 Ks z = -W  from rest (the stuck isotropic grasp)."""
    from scipy.integrate import solve_ivp

    t = np.linspace(0.0, t_end, 5001)
    sol = solve_ivp(lambda _t, y: [y[1], (-weight_n - 3 * ks * y[0] - 3 * rd * y[1]) / mass_kg], (0.0, t_end),
                    [0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-13)
    return axis_metrics(sol.t, sol.y[1], sol.y[0])


def dt_study() -> None:
    """Where the settling-time differences come from: pad inertia and the 2 ms step."""
    c = CASES["stick"]
    fp = c.finger
    mo, m_pad = 0.1, 0.010 + 0.0005  # pad geom mass + slide armature
    print("stick, isotropic grasp, settling time of the sag (2 % band):")
    for label, mass in (("linear ODE, Mo (the graph)", mo), ("linear ODE, Mo + 3 m_pad (pads ride along)", mo + 3 * m_pad)):
        mt = _linear_sag_settling(mass, fp.stiffness_n_per_m, fp.damping_ns_per_m, mo * G)
        print(f"  {label:<44} ts {mt.settling_time_s * 1e3:6.1f} ms  vpk {mt.peak_velocity_m_s * 1e3:7.2f} mm/s")
    for dt in (0.002, 0.001, 0.0005, 0.00025):
        mt = mujoco_run(c, pad_shear=True, noslip_iterations=10, timestep_s=dt).metrics()
        print(f"  MuJoCo pad shear, noslip=10, dt = {dt * 1e3:5.2f} ms       ts {mt.settling_time_s * 1e3:6.1f} ms  "
              f"vpk {mt.peak_velocity_m_s * 1e3:7.2f} mm/s")
    for name in ("slip", "slip_egg"):
        cc = CASES[name]
        mo_c = 0.1 if cc.obj == "tomato" else 0.06
        mt = bondgraph_run(cc, mo_c, "rigid").metrics()
        print(f"{name}: slip onset, rigid pad; graph twin ts {mt.settling_time_s * 1e3:.1f} ms")
        for dt in (0.002, 0.0005):
            for fresh in (False, True):
                mt = mujoco_run(cc, pad_shear=False, fresh_rf=fresh, timestep_s=dt).metrics()
                print(f"  MuJoCo rigid pad, {'current' if fresh else 'shipped'} Rf velocity, dt = {dt * 1e3:4.2f} ms: "
                      f"ts {mt.settling_time_s * 1e3:5.1f} ms, vpk {mt.peak_velocity_m_s * 1e3:8.3f} mm/s")


def rf_scan() -> None:
    """Stability of the explicit Rf force on the pad shear joint (slip case, tomato, 2 ms)."""
    print("slip case with pad shear, steady slip speed vs hand calc, by Rf:")
    for rf in (4.0, 5.0, 6.0, 7.0, 10.0, 15.0, 20.0):
        c = dataclasses.replace(CASES["slip"], finger=dataclasses.replace(CASES["slip"].finger,
                                                                          interface_damping_ns_per_m=rf), t_end_s=0.4)
        v = -(0.1 * G / 3 - c.dry_bound_n()) / rf
        out = []
        for fresh in (False, True):
            r = mujoco_run(c, pad_shear=True, fresh_rf=fresh)
            out.append(f"{'current' if fresh else 'shipped'} {r.final_velocity() * 1e3:8.3f}")
        print(f"  Rf = {rf:4.0f}: hand {v * 1e3:8.3f} mm/s; MuJoCo Rf velocity " + ", ".join(out) + " mm/s")


def hold_study(seconds: float = 5.0) -> None:
    """Holding a gripped object under full gravity: creep vs no-slip iterations, and step cost.

    Rigid pads (so the drift is interface creep only), grip closed with gravity off, then
    gravity on for everything and ``seconds`` of holding; step time with the compiled kernel.
    """
    print(f"hold {seconds:.0f} s under full gravity, rigid pad, 1 N grip: drift relative to the gripper")
    for obj in ("tomato", "egg"):
        for ns in (0, 3, 10):
            case = Case("hold", obj=obj)
            sim = _build_sim(case, pad_shear=False)
            m, d = sim.model, sim.data
            m.opt.noslip_iterations = ns
            g0 = m.opt.gravity.copy()
            m.opt.gravity[:] = 0.0
            dh = DHTable.from_model(m, site=f"{GRIPPER_PREFIX}grasp_center")
            sim.reset(arm_qpos=dh.inverse(HOLD_POINT, -math.pi / 2))
            site, ob, qa = sim.gripper.grasp_site, sim.object_body, sim.object_qadr
            d.qpos[qa:qa + 3] = d.site_xpos[site]
            if obj == "egg":
                d.qpos[qa + 3:qa + 7] = [math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]
            mujoco.mj_forward(m, d)
            sim.gripper.set_grip(d, 1.0)
            sim.step(400)
            m.opt.gravity[:] = g0
            sim.step(50)  # the weight comes on; start counting after the first transient

            def rel():
                return d.xpos[ob, 2] - d.site_xpos[site, 2]

            z0, n = rel(), int(round(seconds / m.opt.timestep))
            t = time.perf_counter()
            sim.step(n)
            us = (time.perf_counter() - t) / n * 1e6
            print(f"  {obj:<6} noslip={ns:2d}: drift {(rel() - z0) * 1e3:8.3f} mm, {us:5.1f} us/step "
                  f"({'kernel' if sim.compiled else 'Python'})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", default=list(CASES), help=f"cases to run (default all: {', '.join(CASES)})")
    ap.add_argument("--dt-study", action="store_true", help="settling time vs pad inertia and time step")
    ap.add_argument("--rf-scan", action="store_true", help="stability of the explicit Rf force with pad shear")
    ap.add_argument("--hold-study", action="store_true", help="creep of a held object vs no-slip iterations")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.dt_study or args.rf_scan or args.hold_study:
        if args.dt_study:
            dt_study()
        if args.rf_scan:
            rf_scan()
        if args.hold_study:
            hold_study()
        print(f"\n({time.perf_counter() - t0:.1f} s)")
        return 0
    print("sag: object displacement relative to the gripper; slip: relative to the pad surfaces; v_end: mean "
          "sag velocity over the last 50 ms; vpk, ts, steady: metrics.axis_metrics (2 % band) of the sag trace")
    for name in args.cases:
        case = CASES[name]
        fp = case.finger
        print(f"\n{name}: {case.obj}, F = {case.grip_force_n} N, Ks = {fp.stiffness_n_per_m}, Rd = {fp.damping_ns_per_m}, "
              f"Rf = {fp.interface_damping_ns_per_m}, Mf = {fp.mass_kg}, mu*s = {case.mu_surface:.3f}, m = "
              f"{fp.friction_exponent}; dry bound {case.dry_bound_n():.4f} N/pad "
              f"(MuJoCo {case.dry_bound_n(True):.4f})")
        traces = compare(case)
        mj = traces["mj"]
        mo = mj.info["object_mass_kg"]
        share = mo * G / 3
        v_pred = -max(share - case.dry_bound_n(), 0.0) / fp.interface_damping_ns_per_m
        v_lin = -max(share - case.dry_bound_n(True), 0.0) / fp.interface_damping_ns_per_m
        print(f"  Mo = {mo:.4f} kg, weight share {share:.4f} N/pad; hand-calc slip speed {v_pred * 1e3:.4f} mm/s "
              f"(MuJoCo's eq. 6: {v_lin * 1e3:.4f}), iso pad shear sag Mo g/(3 Ks) = {-share / fp.stiffness_n_per_m * 1e3:.4f} mm,"
              f" Rf time constant Mo/(3 Rf) = {mo / (3 * fp.interface_damping_ns_per_m) * 1e3:.2f} ms")
        tp = case.t_end_s
        print(f"  {'model':<40} {'sag@T mm':>9} {'slip@T mm':>9} {'v_end mm/s':>9} {'vpk mm/s':>9} {'ts ms':>6}  "
              f"{'steady mm':>9}    (T = {tp} s)")
        for key in ORDER:
            if key in traces:
                print(_row(traces[key], tp))
        print(f"  MuJoCo: settled N = {np.round(mj.info['settled_normal_force_n'], 4)} N, pad deflection "
              f"{np.round(mj.info['pad_deflection_m'] * 1e3, 3)} mm (F/Ks = {case.grip_force_n / fp.stiffness_n_per_m * 1e3:.3f}),"
              f" hand motion {np.round(mj.info['hand_motion_m'] * 1e6, 2)} um")
    if "stick" in args.cases:
        c = soft_friction_creep(CASES["stick"])
        print(f"\nstock MuJoCo stick-regime creep per pad: predicted -R f/B = {np.round(c['predicted_m_s'] * 1e3, 4)} mm/s, "
              f"measured {np.round(c['measured_m_s'] * 1e3, 4)} mm/s (row force {np.round(c['row_force_n'], 4)} N)")
    print(f"\n({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
