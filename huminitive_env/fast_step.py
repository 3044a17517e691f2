"""ctypes binding of the compiled substep kernel (``huminitive_env/_csrc/substep.c``).

The kernel runs the per-physics-step work of :meth:`PickPlaceSim.substep` (PID, an identified
model's sensor offsets and actuator chain, joint
friction bound -- constant or load-dependent --, gripper contact laws, mj_step, damage monitor) in C, on the very arrays the
Python objects own: the PID's state vectors, the model and data of the simulation. It is a
speed path, not a second model: ``tests/test_fast_step.py`` holds it to the Python path.

:func:`kernel_available` says whether the extension was built for the MuJoCo in use; if not,
callers use the Python path (same physics, slower).
"""

from __future__ import annotations

import ctypes
import importlib.util

import mujoco
import numpy as np

__all__ = ["kernel_available", "SubstepKernel"]

_MAXJ, _NPAD, _MAXFX = 8, 3, 8
_dp = ctypes.POINTER(ctypes.c_double)
_FX_KIND = {"sensor_offset": 1, "lag": 2, "saturation": 3, "delay": 4}


class _HmFx(ctypes.Structure):
    _fields_ = [
        ("kind", ctypes.c_int), ("n", ctypes.c_int),
        ("col", ctypes.c_int * _MAXJ), ("midx", ctypes.c_int * _MAXJ),
        ("p", _dp), ("y", _dp),
        ("nbuf", ctypes.c_int), ("mdel", ctypes.c_int), ("fdel", ctypes.c_double), ("kdel", ctypes.c_longlong),
    ]


class _HmKernel(ctypes.Structure):
    _fields_ = [
        ("nj", ctypes.c_int),
        ("qadr", ctypes.c_int * _MAXJ), ("dof", ctypes.c_int * _MAXJ), ("act", ctypes.c_int * _MAXJ),
        ("use_pid", ctypes.c_int), ("anti_windup", ctypes.c_int),
        ("target", _dp), ("kp", _dp), ("ki_dt", _dp), ("a", _dp), ("b", _dp), ("umax", _dp), ("umin", _dp),
        ("int_hi", _dp), ("int_lo", _dp),
        ("x", _dp), ("d", _dp), ("s_prev", _dp),
        ("tc", _dp), ("dtau", _dp), ("neg_ct", _dp),
        ("use_load", ctypes.c_int), ("body", ctypes.c_int * _MAXJ), ("mur", _dp), ("reaction", _dp),
        ("use_gripper", ctypes.c_int),
        ("touch_adr", ctypes.c_int * _NPAD), ("pair", ctypes.c_int * _NPAD),
        ("pad_body", ctypes.c_int * _NPAD), ("pad_site", ctypes.c_int * _NPAD),
        ("mu_s", _dp), ("mexp", _dp), ("rf", _dp), ("rf_applied", _dp),
        ("n_floor", ctypes.c_double),
        ("object_body", ctypes.c_int), ("object_geom", ctypes.c_int),
        ("work_j", ctypes.c_double), ("peak_force_n", ctypes.c_double), ("max_depth_m", ctypes.c_double),
        ("timing", ctypes.c_int), ("mjstep_s", ctypes.c_double),
        ("use_fx", ctypes.c_int), ("n_sense", ctypes.c_int), ("n_act", ctypes.c_int),
        ("sense", _HmFx * _MAXFX), ("actfx", _HmFx * _MAXFX),
        ("nm", ctypes.c_int), ("mcol", ctypes.c_int * _MAXJ), ("cmd", _dp),
    ]


_LIB = None
_LIB_ERROR = ""


def _load():
    global _LIB, _LIB_ERROR
    if _LIB is not None or _LIB_ERROR:
        return _LIB
    spec = importlib.util.find_spec("huminitive_env._substep")
    if spec is None or spec.origin is None:
        _LIB_ERROR = "the compiled kernel huminitive_env._substep is not built"
        return None
    lib = ctypes.CDLL(spec.origin)
    lib.hm_substeps.restype = ctypes.c_int
    lib.hm_substeps.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.POINTER(_HmKernel), ctypes.c_int]
    if lib.hm_kernel_size() != ctypes.sizeof(_HmKernel):
        _LIB_ERROR = "kernel struct layout mismatch"
        return None
    if lib.hm_header_version() != mujoco.mj_version():
        _LIB_ERROR = f"kernel built for MuJoCo {lib.hm_header_version()}, running {mujoco.mj_version()}"
        return None
    _LIB = lib
    return lib


def kernel_available() -> bool:
    """True if the compiled kernel is built for the running MuJoCo."""
    return _load() is not None


def kernel_unavailable_reason() -> str:
    _load()
    return _LIB_ERROR


def _ptr(a: np.ndarray):
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        raise ValueError("kernel arrays must be contiguous float64")
    return a.ctypes.data_as(_dp)


class SubstepKernel:
    """The compiled substep loop bound to one arm (and optionally a PID and a gripper).

    Args:
        arm: the :class:`~huminitive_env.arm.ArmSim` whose joints carry the friction.
        pid: the PID whose state vectors the kernel advances (None: torques come from ctrl).

    Call :meth:`bind_gripper` to add the gripper laws and the damage monitor, and
    :meth:`bind_identified` to add an identified model's sensor offsets and actuator chain. Rebind
    after changing parameters (the kernel copies gains and coefficients when bound).
    """

    def __init__(self, arm, pid=None):
        lib = _load()
        if lib is None:
            raise RuntimeError(f"compiled kernel unavailable: {_LIB_ERROR}")
        if pid is not None and pid._methods != ("forward_euler", "backward_euler", "error"):
            raise ValueError(f"the kernel implements the default PID discretisation only, not {pid._methods}")
        self._lib = lib
        self._k = _HmKernel()
        self._keep: list[np.ndarray] = []
        self._gripper_keep: list[np.ndarray] = []
        self.arm, self.pid = arm, pid
        self._gripper_args = None
        self._identified_args = None
        self._fx_keep: list = []
        self._fx_arrays: list = []  # (state dict, key, array the kernel points at)
        self._fx_delays: list = []  # (index into act, state dict)
        self._fx_states: list = []  # the identified model's state dicts when bound
        arm.kernels.add(self)
        self.bind()

    def _arr(self, a, keep: list) -> "ctypes.POINTER(ctypes.c_double)":
        a = np.ascontiguousarray(a, dtype=np.float64)
        keep.append(a)
        return _ptr(a)

    def bind(self) -> None:
        """(Re)read the arm's joints, friction coefficients and the PID's gains and state (and the
        gripper's coefficients, if bound)."""
        k, arm, pid, fr = self._k, self.arm, self.pid, self.arm.friction
        self._keep = []
        nj = arm.n_joints
        if nj > _MAXJ:
            raise ValueError(f"kernel supports at most {_MAXJ} joints")
        k.nj = nj
        for i in range(nj):
            k.qadr[i], k.dof[i], k.act[i] = int(arm.qpos_adr[i]), int(arm.dofs[i]), int(arm.actuators[i])
        # The applier's own arrays (no copies): wear updates of tc/mur in place reach the kernel, and
        # the kernel's reaction forces land where the Python path puts them.
        for a in (fr._tc, fr._dtau, fr._neg_ct, fr._mur, fr.reaction_force_n):
            _ptr(a)  # checks contiguous float64
        self._keep += [fr._tc, fr._dtau, fr._neg_ct, fr._mur, fr.reaction_force_n]
        k.tc, k.dtau, k.neg_ct = _ptr(fr._tc), _ptr(fr._dtau), _ptr(fr._neg_ct)
        k.use_load = int(fr.load_dependent)
        for i in range(nj):
            k.body[i] = int(fr.bodies[i])
        k.mur, k.reaction = _ptr(fr._mur), _ptr(fr.reaction_force_n)
        self._target = np.zeros(nj)
        k.target = _ptr(self._target)
        k.use_pid = 0
        if pid is not None:
            k.anti_windup = int(pid.anti_windup)
            for name, arr in (("kp", pid._kp), ("ki_dt", pid._ki_dt), ("a", pid._a), ("b", pid._b),
                              ("umax", pid._umax), ("umin", pid._umin), ("int_hi", pid._int_limit),
                              ("int_lo", pid._int_lower)):
                setattr(k, name, self._arr(np.broadcast_to(arr, (nj,)), self._keep))
            # PID state: the Python PID's own arrays, so both paths share one state.
            self._keep += [pid._x, pid._d, pid._s_prev]
            k.x, k.d, k.s_prev = _ptr(pid._x), _ptr(pid._d), _ptr(pid._s_prev)
        if self._gripper_args is not None:
            self.bind_gripper(*self._gripper_args)
        if self._identified_args is not None:
            self.bind_identified(*self._identified_args)

    def bind_identified(self, identified, torque_command: np.ndarray) -> None:
        """Add the per-step effects of an identified model
        (:class:`~huminitive_env.identified_physics.IdentifiedPhysics`, bound and reset; its
        :attr:`~huminitive_env.identified_physics.IdentifiedPhysics.kernel_runs_per_step` must
        hold): its sensor offsets before the PID and its actuator chain after it. While no PID
        target is given, the chain acts on ``torque_command`` [N m] (arm order, read at every
        substep; the caller keeps it and updates it in place). The effects' state arrays are the
        identified model's own, so both paths share one state."""
        k = self._k
        sensors, actuators = identified.kernel_plan()
        if len(identified.joints) > _MAXJ or len(sensors) > _MAXFX or len(actuators) > _MAXFX:
            raise ValueError(f"kernel supports at most {_MAXJ} joints and {_MAXFX} effects of each kind")
        _ptr(torque_command)  # checks contiguous float64
        self._identified_args = (identified, torque_command)
        self._fx_keep, self._fx_arrays, self._fx_delays = [torque_command], [], []
        self._fx_states = list(identified._act_states)
        k.nm = len(identified.joints)
        for i, c in enumerate(identified._cols):
            k.mcol[i] = int(c)
        for slot, plan in ((k.sense, sensors), (k.actfx, actuators)):
            for f, d in enumerate(plan):
                fx = slot[f]
                fx.kind, fx.n = _FX_KIND[d["kind"]], len(d["cols"])
                for i, (c, mi) in enumerate(zip(d["cols"], d["midx"])):
                    fx.col[i], fx.midx[i] = int(c), int(mi)
                if "p" in d:
                    fx.p = _ptr(d["p"])
                    self._fx_keep.append(d["p"])
                st = d.get("state")
                if d["kind"] == "lag":
                    self._fx_arrays += [(st, "y", st["y"]), (st, "a", st["a"])]
                    fx.y = _ptr(st["y"])
                elif d["kind"] == "delay":
                    buf = st["buf"]
                    if buf.shape != (buf.shape[0], k.nm):
                        raise ValueError("delay buffer must hold one row of the model's joints per step")
                    self._fx_arrays.append((st, "buf", buf))
                    fx.y = _ptr(buf)
                    fx.nbuf, fx.mdel, fx.fdel = buf.shape[0], d["m"], d["f"]
                    self._fx_delays.append((f, st))
        k.n_sense, k.n_act = len(sensors), len(actuators)
        k.cmd = _ptr(torque_command)
        k.use_fx = 1

    def _sync_identified(self) -> None:
        """Rebind if the identified model's states were replaced (not updated in place)."""
        states = self._identified_args[0]._act_states
        if len(states) != len(self._fx_states) or any(a is not b for a, b in zip(states, self._fx_states)) \
                or any(st.get(key) is not arr for st, key, arr in self._fx_arrays):
            self.bind_identified(*self._identified_args)

    def bind_gripper(self, gripper, object_name: str, object_body: int, object_geom: int) -> None:
        """Add the gripper's eq. 6 and Rf laws for ``object_name`` and the damage monitor."""
        from huminitive_env.gripper import N_FLOOR_N

        k = self._k
        self._gripper_args = (gripper, object_name, object_body, object_geom)
        gripper.kernels.add(self)
        self._gripper_keep = [gripper.rf_applied]  # the kernel writes into it: keep it alive
        for i in range(_NPAD):
            k.touch_adr[i] = int(gripper.touch_adr[i])
            k.pair[i] = int(gripper._pairs[object_name][i])
            k.pad_body[i] = int(gripper.pad_bodies[i])
            k.pad_site[i] = int(gripper.pad_sites[i])
        k.mu_s = self._arr(gripper._mu * gripper.objects[object_name].pad_friction_scale, self._gripper_keep)
        k.mexp = self._arr(gripper._mexp, self._gripper_keep)
        k.rf = self._arr(gripper._rf, self._gripper_keep)
        k.rf_applied = _ptr(gripper.rf_applied)  # shared state with the Python path
        k.n_floor = N_FLOOR_N
        k.object_body, k.object_geom = int(object_body), int(object_geom)
        k.use_gripper = 1

    def start_timing(self) -> None:
        """Benchmark aid: from now on, accumulate the wall time spent inside mj_step."""
        self._k.timing, self._k.mjstep_s = 1, 0.0

    @property
    def mjstep_seconds(self) -> float:
        """Wall time spent inside mj_step since :meth:`start_timing` [s]."""
        return float(self._k.mjstep_s)

    def run(self, n: int, q_target=None, work_j: float = 0.0, peak_force_n: float = 0.0,
            max_depth_m: float = 0.0) -> tuple[float, float, float]:
        """``n`` substeps; PID on ``q_target`` [rad] if given (and a PID is bound), else the
        actuators' ctrl as set. Returns the updated (work [J], peak force [N], max depth [m])."""
        k = self._k
        if q_target is not None and self.pid is not None:
            self._target[:] = q_target
            k.use_pid = 1
            k.anti_windup = int(self.pid.anti_windup)  # may be switched at any time
        else:
            k.use_pid = 0
        k.work_j, k.peak_force_n, k.max_depth_m = work_j, peak_force_n, max_depth_m
        if self._identified_args is not None:
            self._sync_identified()
            for f, st in self._fx_delays:
                k.actfx[f].kdel = st["k"]
        rc = self._lib.hm_substeps(self.arm.model._address, self.arm.data._address, ctypes.byref(k), int(n))
        for f, st in self._fx_delays:
            st["k"] = int(k.actfx[f].kdel)
        if rc != 0:
            raise RuntimeError("compiled kernel refused to run (MuJoCo version mismatch)")
        return k.work_j, k.peak_force_n, k.max_depth_m


class _HmObserver(ctypes.Structure):
    _fields_ = [
        ("nq_obs", ctypes.c_int), ("nv_obs", ctypes.c_int),
        ("qpos_src", ctypes.c_int * 24), ("qpos_dst", ctypes.c_int * 24),
        ("qvel_src", ctypes.c_int * 24), ("qvel_dst", ctypes.c_int * 24),
        ("touch_adr", ctypes.c_int * _NPAD),
        ("target_site", ctypes.c_int), ("tool_site", ctypes.c_int),
        ("object_body", ctypes.c_int), ("object_dofadr", ctypes.c_int),
        ("use_target", ctypes.c_int),
        ("target", _dp),
        ("rest_z", ctypes.c_double), ("object_id", ctypes.c_double),
        ("grasp_force_n", ctypes.c_double),
    ]


TASK_FIELDS = ("height", "placement_error", "tool_distance", "pad_max", "n_pressing", "object_speed")
"""Order of the task quantities :meth:`Observer.observe` writes (m, m, m, N, count, m/s)."""


class Observer:
    """Fills an observation vector and the task quantities in C (after ``mj_kinematics``).

    ``qpos_src -> qpos_dst`` and ``qvel_src -> qvel_dst`` are the gathers of state entries into
    the observation; the rest of the layout is PickPlaceEnv's (indices 8-11, 24-26, 40-52).
    """

    def __init__(self, model, data, *, qpos_src, qpos_dst, qvel_src, qvel_dst, touch_adr, target_site,
                 tool_site, object_body, object_dofadr, rest_z, object_id, grasp_force_n, n_obs):
        lib = _load()
        if lib is None:
            raise RuntimeError(f"compiled kernel unavailable: {_LIB_ERROR}")
        lib.hm_observe.restype = None
        lib.hm_observe.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.POINTER(_HmObserver), _dp, _dp]
        if lib.hm_observer_size() != ctypes.sizeof(_HmObserver):
            raise RuntimeError("observer struct layout mismatch")
        self._lib, self.model, self.data = lib, model, data
        o = self._o = _HmObserver()
        for name, count, arr in (("qpos", "nq_obs", (qpos_src, qpos_dst)), ("qvel", "nv_obs", (qvel_src, qvel_dst))):
            src, dst = (np.asarray(a, dtype=int) for a in arr)
            if len(src) != len(dst) or len(src) > 24:
                raise ValueError(f"bad {name} gather")
            setattr(o, count, len(src))
            for i, (s, d) in enumerate(zip(src, dst)):
                getattr(o, f"{name}_src")[i], getattr(o, f"{name}_dst")[i] = int(s), int(d)
        for i in range(_NPAD):
            o.touch_adr[i] = int(touch_adr[i])
        o.target_site, o.tool_site = int(target_site), int(tool_site)
        o.object_body, o.object_dofadr = int(object_body), int(object_dofadr)
        o.rest_z, o.object_id, o.grasp_force_n = float(rest_z), float(object_id), float(grasp_force_n)
        self.target = np.zeros(4)
        o.target = _ptr(self.target)
        self.obs = np.zeros(n_obs)
        self.task = np.zeros(len(TASK_FIELDS))
        self._obs_p, self._task_p = _ptr(self.obs), _ptr(self.task)

    def observe(self, q_target=None) -> None:
        """Update :attr:`obs` and :attr:`task` from the current state."""
        if q_target is not None:
            self.target[:] = q_target
            self._o.use_target = 1
        else:
            self._o.use_target = 0
        self._lib.hm_observe(self.model._address, self.data._address, ctypes.byref(self._o), self._obs_p, self._task_p)
