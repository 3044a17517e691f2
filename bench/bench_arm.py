"""Benchmark: raw mj_step rate of the arm vs the rate with the paper's friction applied.

Prints steps per second for (a) bare ``mujoco.mj_step`` on the arm scene, (b) ``ArmSim.step``
with the friction bound refreshed before every physics step, in Python and in the compiled
kernel, (c) the same plus the PID at the physics rate (Python PID), (d) the load-dependent pin
friction (:class:`~huminitive_env.params.PinJointFriction` on every joint: one extra
``mj_rnePostConstraint`` per step) in Python and in the kernel, and the ratios to (a) and of
(d) to (b), all measured in this one run (best of ``--repeats``).

    python bench/bench_arm.py [--steps 20000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from huminitive_env.arm import ARM_JOINT_NAMES, ArmSim
from huminitive_env.params import ArmParams, PinJointFriction
from huminitive_env.pid import PID


def _rate(fn, steps: int, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(steps)
        best = min(best, time.perf_counter() - t0)
    return steps / best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    sim = ArmSim(compiled=False)
    m, d = sim.model, sim.data
    sim_c = ArmSim(compiled=True)
    tau = np.array([30.0, 10.0, -5.0, 2.0])  # yaw slides, others near stick: both friction regimes

    def raw(n):
        # Same constraint set as the friction runs: a constant dry-friction bound (breakaway).
        sim.reset()
        m.dof_frictionloss[sim.dofs] = [sim.params.friction_for(j).breakaway_torque_nm for j in sim.joint_names]
        d.ctrl[sim.actuators] = tau
        mujoco.mj_step(m, d, nstep=n)

    def stepping(arm: ArmSim):
        """n physics steps of ``arm`` under the constant torque ``tau`` (its friction applied per step)."""

        def run(n):
            arm.reset()
            arm.step(tau, n_substeps=n)

        return run

    with_friction, with_friction_compiled = stepping(sim), stepping(sim_c)

    pid = PID([sim.params.pid_for(j) for j in sim.joint_names], dt=sim.dt, torque_limit_nm=sim.torque_limit_nm)
    q_ref = np.array([0.3, 1.2, -1.2, -1.4])

    def with_friction_and_pid(n):
        sim.reset()
        pid.reset()
        for _ in range(n):
            sim.step(pid(q_ref, d.qpos[sim.qpos_adr]))

    load = ArmParams.uniform(ARM_JOINT_NAMES, PinJointFriction())
    with_load_friction = stepping(ArmSim(params=load, compiled=False))
    with_load_friction_compiled = stepping(ArmSim(params=load, compiled=True))

    r_raw = _rate(raw, args.steps, args.repeats)
    r_ld = _rate(with_load_friction, args.steps, args.repeats)
    r_ldc = _rate(with_load_friction_compiled, args.steps, args.repeats)
    r_fr = _rate(with_friction, args.steps, args.repeats)
    r_pid = _rate(with_friction_and_pid, args.steps, args.repeats)
    r_frc = _rate(with_friction_compiled, args.steps, args.repeats)
    print(f"mujoco {mujoco.__version__}, arm scene, dt = {sim.dt * 1e3:g} ms, {args.steps} steps, best of {args.repeats}")
    print("(raw: mj_step(nstep=n) with a constant dry-friction bound; the friction runs follow the paper's law,")
    print(" so the trajectories differ slightly: a ratio near 1 means the friction update costs ~nothing)")
    print(f"raw mj_step                : {r_raw:12,.0f} steps/s  ({1e6 / r_raw:6.2f} us/step)")
    print(f"ArmSim.step (friction, Py) : {r_fr:12,.0f} steps/s  ({1e6 / r_fr:6.2f} us/step)  raw/this = {r_raw / r_fr:.2f}")
    print(f"ArmSim.step (friction, C)  : {r_frc:12,.0f} steps/s  ({1e6 / r_frc:6.2f} us/step)  raw/this = {r_raw / r_frc:.2f}")
    print(f"friction + PID (Python)    : {r_pid:12,.0f} steps/s  ({1e6 / r_pid:6.2f} us/step)  raw/this = {r_raw / r_pid:.2f}")
    print(f"load friction (Py)         : {r_ld:12,.0f} steps/s  ({1e6 / r_ld:6.2f} us/step)  raw/this = {r_raw / r_ld:.2f}"
          f"  constant(Py)/this = {r_fr / r_ld:.2f}")
    print(f"load friction (C)          : {r_ldc:12,.0f} steps/s  ({1e6 / r_ldc:6.2f} us/step)  raw/this = "
          f"{r_raw / r_ldc:.2f}  constant(C)/this = {r_frc / r_ldc:.2f}")


if __name__ == "__main__":
    main()
