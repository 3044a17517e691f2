"""The model under identification: an MJCF (the built-in arm or the user's) plus effects.

:class:`ModelContext` reads everything the workflow needs from the compiled MJCF -- joint
names, dofs, ranges, actuators, the payload body, the diagonal inertia -- so nothing assumes
the built-in arm's geometry. :class:`Model` adds the effect list and the model file
(``"format": "huminitive-model"``, version 1, see ``docs/identify.md``).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Iterable, Sequence

import mujoco
import numpy as np

from huminitive_env.assets_path import arm_scene_xml
from huminitive_env.identify.effects import Effect, get_effect, load_plugin
from huminitive_env.identify.io import write_json_atomic
from huminitive_env.params import ArmParams, JointFriction, PIDGains

__all__ = ["ModelContext", "Model", "MODEL_FORMAT", "MODEL_VERSION", "BUILTIN"]

MODEL_FORMAT = "huminitive-model"
MODEL_VERSION = 1
BUILTIN = "builtin:huminitive_arm"
_ONE_DOF = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


class ModelContext:
    """Joint bookkeeping of one MJCF, read from its compiled model.

    Args:
        mjcf: path to an MJCF file or a URDF (``*.urdf``, see :mod:`huminitive_env.identify.urdf`:
            a ``world`` link is removed, missing meshes dropped, a torque motor added per joint
            when the file has no actuators; what was done is in :attr:`notes`), or ``None`` /
            :data:`BUILTIN` for the built-in arm scene.
        joints: the identified joints (default: every 1-dof joint that has exactly one joint
            actuator, in model order).
        payload_body: the body the ``payload`` effect's point mass belongs to (its mass and first
            moment are in this body's frame); default: the body of the deepest identified joint
            (the last body of their kinematic chain).
    """

    def __init__(self, mjcf: str | Path | None = None, joints: Sequence[str] | None = None,
                 payload_body: str | None = None):
        self._xml = None
        self.notes: list[str] = []
        """What loading changed or added (URDF import), one sentence each; the CLI prints them."""
        is_urdf = False
        if mjcf in (None, BUILTIN):
            self.mjcf = None
            path = arm_scene_xml()
        elif str(mjcf).startswith("builtin:"):
            self.mjcf = str(mjcf)
            path = self._builtin_path(self.mjcf)
        else:
            self.mjcf = str(mjcf)
            path = Path(mjcf)
            if not path.is_file():
                raise FileNotFoundError(f"MJCF file not found: {path}")
            from huminitive_env.identify.urdf import is_urdf as _is_urdf, urdf_to_mjcf

            if _is_urdf(path):
                is_urdf = True
                self._xml, self.notes = urdf_to_mjcf(path)
        self.path = Path(path)
        try:
            self.model = (mujoco.MjModel.from_xml_string(self._xml) if self._xml is not None
                          else mujoco.MjModel.from_xml_path(str(self.path)))
        except Exception as exc:  # mujoco raises ValueError with the compiler message
            raise ValueError(f"{self.path}: MuJoCo could not compile the model: {exc}") from None
        m = self.model
        if joints is None:
            joints = [m.joint(i).name for i in range(m.njnt)
                      if int(m.jnt_type[i]) in _ONE_DOF and len(self._actuators_of(i)) == 1 and m.joint(i).name]
            if not joints:
                raise ValueError(f"{self.path}: no 1-dof joint with exactly one joint actuator"
                                 + ("" if is_urdf else " (add <motor joint=\"...\"/> under <actuator> for every "
                                    "identified joint, or pass a URDF: its joints get torque motors)"))
        self.joints = tuple(joints)
        self.jids, self.dofs, self.qadr, self.actuators = [], [], [], []
        for j in self.joints:
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)
            if jid < 0:
                raise ValueError(f"unknown joint {j!r} (column q_{j}): not in {self.path}; its joints are "
                                 f"{[m.joint(i).name for i in range(m.njnt)]}")
            if int(m.jnt_type[jid]) not in _ONE_DOF:
                raise ValueError(f"joint {j!r} in {self.path} is not a hinge or slide joint")
            acts = self._actuators_of(jid)
            if len(acts) != 1:
                hint = (f" (add <motor joint=\"{j}\"/> under <actuator>, or pass a URDF: its joints get torque "
                        "motors)" if not acts else " (keep one, e.g. the torque motor)")
                raise ValueError(f"joint {j!r} in {self.path} needs exactly one joint actuator, found "
                                 f"{len(acts)}{hint}")
            self.jids.append(jid)
            self.dofs.append(int(m.jnt_dofadr[jid]))
            self.qadr.append(int(m.jnt_qposadr[jid]))
            self.actuators.append(acts[0])
        self.jids = np.array(self.jids)
        self.dofs = np.array(self.dofs)
        self.qadr = np.array(self.qadr)
        self.actuators = np.array(self.actuators)
        self.actuator_names = [m.actuator(a).name for a in self.actuators]
        self.ranges = {j: (float(m.jnt_range[i, 0]), float(m.jnt_range[i, 1])) if m.jnt_limited[i]
                       else (-math.inf, math.inf) for j, i in zip(self.joints, self.jids)}
        self.torque_limit = np.array([m.actuator_ctrlrange[a, 1] if m.actuator_ctrllimited[a] else np.inf
                                      for a in self.actuators])
        self.gear = np.array([m.actuator_gear[a, 0] for a in self.actuators])
        self.position_units = ["m" if int(m.jnt_type[i]) == int(mujoco.mjtJoint.mjJNT_SLIDE) else "rad"
                               for i in self.jids]
        """Each identified joint's position unit: "rad" (hinge) or "m" (slide; its effort is in N)."""
        self.mjcf_damping = m.dof_damping[self.dofs].copy()
        self.mjcf_frictionloss = m.dof_frictionloss[self.dofs].copy()
        self.joint_body = {j: m.body(int(m.jnt_bodyid[i])).name for j, i in zip(self.joints, self.jids)}
        # Payload body: the deepest identified joint's body (no site names assumed), or the user's.
        deepest = max(self.jids, key=lambda i: _depth(m, int(m.jnt_bodyid[i])))
        self.default_payload_body = m.body(int(m.jnt_bodyid[deepest])).name
        self.payload_body_named: str | None = None
        """The payload body the user named (None: the default); written to the model file."""
        self._set_payload_body(payload_body)
        self.home = self._home()
        d = mujoco.MjData(m)
        d.qpos[:] = self.home_full
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        self.inertia_diag = {j: float(M[dof, dof]) for j, dof in zip(self.joints, self.dofs)}
        self.dt = float(m.opt.timestep)
        self.rotor_of: dict[str, str] = {}
        self.rotor_omega: dict[str, float] = {}
        """Each transmission's resonance [rad/s] as built (elasticity, backlash): the simulation's step resolves it."""

    def _set_payload_body(self, name: str | None) -> None:
        m = self.model
        if name is not None:
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, str(name))
            if bid < 0 or not name:
                bodies = [m.body(i).name for i in range(1, m.nbody)]
                raise ValueError(f"payload body {name!r} is not a body of {self.name}; its bodies are {bodies}")
            moved = {int(m.jnt_bodyid[i]) for i in self.jids}
            b = bid
            while b > 0 and b not in moved:
                b = int(m.body_parentid[b])
            if b <= 0:
                raise ValueError(f"payload body {name!r} of {self.name} is not moved by any identified joint "
                                 f"{list(self.joints)}: a payload on it would not show in the data")
        self.payload_body_named = None if name is None else str(name)
        self.payload_body = self.payload_body_named or self.default_payload_body
        # kept for code written against the earlier tool-point API: the payload body's origin
        self.tool_body = self.payload_body
        self.tool_pos = (0.0, 0.0, 0.0)

    def with_payload_body(self, name: str | None) -> "ModelContext":
        """A shallow copy whose payload body is ``name`` (None: the default)."""
        new = object.__new__(ModelContext)
        new.__dict__.update(self.__dict__)
        new.rotor_of = {}
        new.rotor_omega = {}
        new._set_payload_body(name)
        return new

    def _builtin_path(self, name: str) -> Path:
        """Generated built-in models (``builtin:huminitive_grasp_rig``): the XML is kept in memory."""
        from huminitive_env.identify.grasp_rig import GRASP_RIG, grasp_rig_xml

        if name != GRASP_RIG:
            raise ValueError(f"unknown built-in model {name!r}; built-in models are {BUILTIN!r}, {GRASP_RIG!r}")
        self._xml = grasp_rig_xml()
        return Path(name)

    def _actuators_of(self, jid: int) -> list[int]:
        m = self.model
        return [a for a in range(m.nu) if m.actuator_trnid[a, 0] == jid
                and int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)]

    def _home(self) -> np.ndarray:
        m = self.model
        kid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
        q = m.key_qpos[kid].copy() if kid >= 0 else m.qpos0.copy()
        self.home_full = q
        return q[self.qadr].copy()

    # ------------------------------------------------------------------ helpers
    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def name(self) -> str:
        return self.mjcf or BUILTIN

    def zeros(self) -> np.ndarray:
        return np.zeros(self.n_joints)

    def joint_index(self, names: Iterable[str]) -> np.ndarray:
        key = tuple(names)
        cache = self.__dict__.setdefault("_idx_cache", {})
        if key not in cache:
            cache[key] = np.array([self.joints.index(j) for j in key], dtype=np.intp)
        return cache[key]

    def load_spec(self) -> mujoco.MjSpec:
        if self._xml is not None:
            return mujoco.MjSpec.from_string(self._xml)
        return mujoco.MjSpec.from_file(str(self.path))

    def with_dt(self, dt: float) -> "ModelContext":
        """A shallow copy whose sample period ``dt`` [s] is the data's (the physics step stays the MJCF's)."""
        new = object.__new__(ModelContext)
        new.__dict__.update(self.__dict__)
        new.dt = float(dt)
        new.rotor_of = {}
        new.rotor_omega = {}
        return new


def _depth(m, body: int) -> int:
    d = 0
    while body > 0:
        body = int(m.body_parentid[body])
        d += 1
    return d


class Model:
    """Nominal MJCF plus a list of :class:`Effect` instances with their parameters.

    >>> Model()                                   # built-in arm, rigid body only
    >>> Model(effects=[Coulomb(torque_nm=0.4)])   # plus Coulomb friction on every joint
    >>> Model.load("identified.json")
    """

    def __init__(self, mjcf: str | Path | None = None, effects: Sequence[Effect] = (), joints=None,
                 plugins: Sequence[str] = (), ctx: ModelContext | None = None, name: str = "model",
                 payload_body: str | None = None):
        self.plugins = [str(p) for p in plugins]
        for p in self.plugins:
            load_plugin(p)
        if ctx is None:
            ctx = ModelContext(mjcf, joints, payload_body=payload_body)
        elif payload_body is not None and payload_body != ctx.payload_body_named:
            ctx = ctx.with_payload_body(payload_body)
        self.ctx = ctx
        self.name = name
        self.effects: list[Effect] = []
        for e in effects:
            self.add(e)

    # ---------------------------------------------------------------- effects
    def add(self, effect: Effect | str, **values) -> "Model":
        """Add an effect (instance, or library name plus parameter values); returns self."""
        if isinstance(effect, str):
            effect = get_effect(effect)(**values)
        elif isinstance(effect, type) and issubclass(effect, Effect):
            effect = effect(**values)
        effect.bind(self.ctx.joints)
        for e in self.effects:
            if e.name == effect.name and set(e.joints) & set(effect.joints):
                raise ValueError(f"effect {effect.name!r} is already in the model on joints "
                                 f"{sorted(set(e.joints) & set(effect.joints))}")
        self.effects.append(effect)
        return self

    def with_effects(self, effects: Sequence[Effect], name: str | None = None) -> "Model":
        """A new model on the same MJCF with ``effects`` replacing the current list."""
        m = Model(ctx=self.ctx, plugins=self.plugins, name=name or self.name)
        for e in effects:
            m.add(e)
        return m

    def plus(self, effect: Effect, name: str | None = None) -> "Model":
        return self.with_effects(list(self.effects) + [effect], name=name)

    def effect_names(self) -> list[str]:
        return [e.name for e in self.effects]

    def get(self, name: str) -> Effect | None:
        return next((e for e in self.effects if e.name == name), None)

    def describe(self) -> str:
        parts = [f"{e.name}({','.join(e.joints)})" for e in self.effects]
        return "rigid body" + ("".join(" + " + p for p in parts))

    # ---------------------------------------------------------------- friction / ArmSim
    def joint_friction(self) -> dict[str, dict[str, float]]:
        """Per-joint totals of the friction effects (plus the MJCF's own damping and frictionloss)."""
        ctx = self.ctx
        tot = {k: ctx.zeros() for k in ("coulomb_nm", "stribeck_peak_nm", "stribeck_decay_s_per_rad",
                                          "viscous_nms_per_rad")}
        for e in self.effects:
            for k, v in e.friction(ctx, e.values).items():
                if k == "stribeck_decay_s_per_rad":
                    tot[k] = np.where(v > 0, v, tot[k])
                else:
                    tot[k] = tot[k] + v
        return {j: {k: float(tot[k][i]) for k in tot} for i, j in enumerate(ctx.joints)}

    def arm_params(self, pid: PIDGains | dict | None = None) -> ArmParams:
        """The model's joint friction as :class:`~huminitive_env.params.ArmParams` (for ArmSim and the env).

        Non-friction effects (mass, armature, actuator, sensor, transmission) are not expressible in
        ArmParams; use :meth:`to_mjcf` for the body ones.
        """
        fr = {}
        for j, f in self.joint_friction().items():
            tc = f["coulomb_nm"] + float(self.ctx.mjcf_frictionloss[self.ctx.joints.index(j)])
            fr[j] = JointFriction(breakaway_torque_nm=tc + f["stribeck_peak_nm"], coulomb_torque_nm=tc,
                                  viscous_coeff_nms_per_rad=f["viscous_nms_per_rad"]
                                  + float(self.ctx.mjcf_damping[self.ctx.joints.index(j)]),
                                  transition_coeff_s_per_rad=f["stribeck_decay_s_per_rad"] or 10.0)
        if pid is None:
            pids = {}
        elif isinstance(pid, PIDGains):
            pids = {j: pid for j in self.ctx.joints}
        else:
            pids = dict(pid)
        return ArmParams(friction=fr, pid=pids)

    def build_spec(self, ctx: ModelContext | None = None) -> tuple[mujoco.MjSpec, ModelContext]:
        """MjSpec of the MJCF with every effect's structural edit applied (for simulation)."""
        ctx = (ctx or self.ctx).with_dt((ctx or self.ctx).dt)
        spec = ctx.load_spec()
        for e in self.effects:
            e.edit_spec(spec, ctx, e.values)
        return spec, ctx

    def to_mjcf(self, path: str | Path) -> Path:
        """Write the MJCF with the structural effects (payload, link mass, armature, transmissions) applied.

        Friction effects stay out of the XML (they are applied per step, see :meth:`arm_params`).
        """
        from huminitive_env.atomic import write_text_atomic

        from huminitive_env.identify.effects import resolving_step_s

        spec, ctx = self.build_spec()
        # a transmission's resonance: the written model steps fast enough to resolve it
        spec.option.timestep = min(float(spec.option.timestep), resolving_step_s(ctx))
        spec.compile()
        return write_text_atomic(path, spec.to_xml())

    # ---------------------------------------------------------------- model file
    def to_dict(self, extra: dict | None = None) -> dict:
        d = {"format": MODEL_FORMAT, "version": MODEL_VERSION, "mjcf": self.ctx.mjcf or BUILTIN,
             "joints": list(self.ctx.joints), "effects": [e.to_dict() for e in self.effects],
             "plugins": self.plugins, "name": self.name}
        if self.ctx.payload_body_named is not None:
            d["payload_body"] = self.ctx.payload_body_named
        if extra:
            d.update(extra)
        return d

    def save(self, path: str | Path, extra: dict | None = None) -> Path:
        """Write the model file; the MJCF and plugin paths are stored relative to the file's folder (so that the
        file loads from any working directory)."""
        d = self.to_dict(extra)
        folder = Path(path).resolve().parent

        def rel(p: str) -> str:
            if str(p).startswith("builtin:") or not Path(p).exists():
                return p
            try:
                return os.path.relpath(Path(p).resolve(), folder)
            except ValueError:  # another drive
                return str(Path(p).resolve())

        d["mjcf"] = rel(d["mjcf"])
        d["plugins"] = [rel(p) for p in d.get("plugins") or []]
        return write_json_atomic(path, d)

    @classmethod
    def from_dict(cls, d: dict, source: str = "<dict>", mjcf_override: str | None = None,
                  plugins: Sequence[str] = (), payload_body: str | None = None) -> "Model":
        """A model from its file's dict; ``payload_body`` overrides the file's ``payload_body`` key."""
        if d.get("format") != MODEL_FORMAT:
            raise ValueError(f"{source}: field 'format' must be {MODEL_FORMAT!r}, got {d.get('format')!r}")
        if d.get("version") != MODEL_VERSION:
            raise ValueError(f"{source}: model file version {d.get('version')!r}; this reader understands "
                             f"version {MODEL_VERSION}")
        for key, ok, what in (("mjcf", lambda v: isinstance(v, str), "a path or builtin name"),
                              ("joints", lambda v: isinstance(v, list) and all(isinstance(j, str) for j in v),
                               "a list of joint names"),
                              ("plugins", lambda v: isinstance(v, list) and all(isinstance(j, str) for j in v),
                               "a list of .py paths"),
                              ("effects", lambda v: isinstance(v, list), "a list of effect objects")):
            if d.get(key) is not None and not ok(d[key]):
                raise ValueError(f"{source}: field {key!r} must be {what}, got {d[key]!r}")
        all_plugins = list(d.get("plugins") or []) + list(plugins)
        base = Path(source).parent if source not in ("<dict>",) else Path(".")
        resolved = []
        for p in all_plugins:  # relative to the model file (as save writes them), else to the working directory
            pp = Path(p)
            resolved.append(str(pp if pp.is_absolute() or (pp.exists() and not (base / pp).exists()) else base / pp))
        for p in resolved:
            load_plugin(p)
        mjcf = mjcf_override or d.get("mjcf") or BUILTIN
        if (not mjcf_override and not str(mjcf).startswith("builtin:") and not Path(mjcf).is_absolute()
                and ((base / mjcf).exists() or not Path(mjcf).exists())):
            mjcf = str(base / mjcf)
        pb = payload_body if payload_body is not None else d.get("payload_body")
        if pb is not None and not isinstance(pb, str):
            raise ValueError(f"{source}: field 'payload_body' must be a body name, got {pb!r}")
        model = cls(mjcf=mjcf, joints=d.get("joints"), plugins=resolved, name=d.get("name", "model"),
                    payload_body=pb)
        for k, e in enumerate(d.get("effects") or []):
            if not isinstance(e, dict) or not isinstance(e.get("effect"), str):
                raise ValueError(f"{source}: effects[{k}] must be an object with an 'effect' name")
            cls_ = get_effect(e["effect"])
            params = e.get("params") or {}
            if not isinstance(params, dict):
                raise ValueError(f"{source}: effects[{k}].params must be an object {{name: value}}, got {params!r}")
            shared = e.get("shared") or []
            if not (isinstance(shared, list) and all(isinstance(x, str) for x in shared)):
                raise ValueError(f"{source}: effects[{k}].shared must be a list of parameter names, got {shared!r}")
            try:
                eff = cls_(joints=e.get("joints"), **params)
                model.add(eff.sharing(shared) if shared else eff)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{source}: effects[{k}] ({e['effect']}): {exc}") from None
        return model

    @classmethod
    def load(cls, path: str | Path, mjcf_override: str | None = None, plugins: Sequence[str] = (),
             payload_body: str | None = None) -> "Model":
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"model file not found: {path}")
        try:
            d = json.loads(path.read_bytes().decode("utf-8-sig"))
        except UnicodeDecodeError as exc:
            raise ValueError(f"{path}: not a model file (not UTF-8 text: byte {exc.start}); expected the JSON "
                             "written by huminitive-id fit --out") from None
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not valid JSON: {exc}") from None
        if not isinstance(d, dict):
            raise ValueError(f"{path}: a model file must be a JSON object with \"format\": {MODEL_FORMAT!r}, got a "
                             f"{type(d).__name__}")
        return cls.from_dict(d, source=str(path), mjcf_override=mjcf_override, plugins=plugins,
                             payload_body=payload_body)

    def __repr__(self) -> str:
        return f"Model({self.ctx.name}, {self.describe()})"
