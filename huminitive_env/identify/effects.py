"""The library of physical effects, and the public interface for writing one's own.

An effect is a small class with named, unit-carrying, bounded parameters and up to a few
*hooks*. The same hooks serve the simulation (:mod:`huminitive_env.identify.sim`: every
physics step) and the inverse-dynamics residual (:mod:`huminitive_env.identify.residual`:
vectorised over all samples), so an effect written once plugs into ``simulate``, ``compare``,
``diagnose``, ``fit`` and ``report``.

Hooks (all optional; each receives ``p``, a dict ``param name -> value`` where per-joint
parameters are arrays over the effect's joints and shared ones are floats; and ``ctx``, the
:class:`huminitive_env.identify.model.ModelContext` with joint names, dofs, sites):

=============================  ==========================================================
``passive_torque(q, qd, ctx, p)``  generalized torque the effect exerts on the model's joints
                               (shape of ``q``; ``q``, ``qd`` are ``(n_joints,)`` in the
                               simulation and ``(n, n_joints)`` in the residual). The one hook
                               a user effect usually needs: it acts explicitly in the
                               simulation and as ``-passive_torque`` in the residual.
``friction(ctx, p)``           dry/viscous joint friction, applied by the paper's friction
                               route (``dof_frictionloss`` + ``dof_damping``, see
                               :mod:`huminitive_env.friction`): stick-slip without chatter.
``id_torque(b, p)``            extra torque the motors must supply in the residual
                               (``(n, n_joints)``); default ``-passive_torque``.
``actuator_init/actuator_step``  per-step transform of the commanded torque (lag, delay, limit)
``id_actuator(u, b, p)``       the same transform on the whole command history.
``held_actuator(u, dt, ctx, p)``  the same transform, exact for a held command: row ``k`` of
                               ``u`` is held for ``dt`` seconds, the result is each step's mean
                               applied torque. The residual then evaluates the chain on a grid
                               finer than the log (:data:`~huminitive_env.identify.residual.HOLD_STEP_S`)
                               and weights it as the central second difference does; without
                               it (a user effect) the chain acts on the per-sample command.
``friction_bound(m, d, ctx, p)``  state-dependent dry friction in the simulation: the extra
                               ``dof_frictionloss`` [N m] on the model's joints (``(n_joints,)``),
                               evaluated before every physics step from the current ``MjData``
                               (e.g. load-dependent or contact friction); pair it with
                               ``dry_friction`` for the residual.
``sense(q_true, ctx, p)``      measured position from the true one (per step).
``id_shift(b, p)``             ``dq`` with ``q_true = q_measured - dq`` (the residual
                               linearises the rigid-body torque around the measurement).
``edit_spec(spec, ctx, p)``    structural edit of the MJCF (mass, armature, transmissions)
                               before compiling the simulation model.
=============================  ==========================================================

Register a user effect with :func:`register_effect` (or list it as a plugin file in the model
file / ``--plugin`` on the command line); nothing in the library needs to change.
"""

from __future__ import annotations

import copy
import importlib.util
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Iterable, Mapping, Sequence

import mujoco
import numpy as np

__all__ = [
    "Param",
    "Effect",
    "EFFECTS",
    "register_effect",
    "get_effect",
    "load_plugin",
    "effect_table",
    "SIGN_VELOCITY_RAD_S",
    "STICK_VELOCITY_RAD_S",
    "smooth_sign",
    "Coulomb",
    "Viscous",
    "Stribeck",
    "Payload",
    "LinkMass",
    "Armature",
    "ActuatorLag",
    "InputDelay",
    "TorqueSaturation",
    "TorqueBias",
    "TorqueGain",
    "SensorOffset",
    "Backlash",
    "JointElasticity",
    "FIRST_MOMENTS",
    "POINT_INERTIA_KGM2",
]

SIGN_VELOCITY_RAD_S = 0.01
"""Velocity scale of the smooth sign ``tanh(qd / 0.01 rad/s)`` (available to user effects)."""
STICK_VELOCITY_RAD_S = 0.02
"""In the residual a joint counts as at rest (stiction) below this smoothed speed [rad/s]."""


def smooth_sign(x, scale: float = SIGN_VELOCITY_RAD_S):
    return np.tanh(np.asarray(x, dtype=float) / scale)


@dataclass(frozen=True)
class Param:
    """One named parameter of an effect.

    ``lower``/``upper`` bound the fit; ``initial`` starts it (must lie strictly inside);
    ``truth`` is the range :func:`~huminitive_env.identify.makedata.make_data` draws hidden
    values from, multiplied per joint by the model scale named by ``scale`` ("torque": the
    joint's RMS torque in the excitation [N m]; "damping": RMS torque / RMS speed
    [N m s/rad]; "inertia": the joint's diagonal mass-matrix entry [kg m^2]; "command": the
    joint's peak command [N m]; None: absolute).

    ``null`` is the parameter's "no effect" value: the value at which the effect does nothing
    (0 for most, 1 for a gain, ``math.inf`` for a torque limit), or None where it is not
    applicable (a parameter that only shapes the effect, e.g. Stribeck's decay or a rotor
    inertia: the effect vanishes through its other parameter). A fitted interval that contains
    ``null`` does not show the effect.
    """

    name: str
    unit: str
    lower: float
    upper: float
    initial: float
    description: str
    per_joint: bool = True
    truth: tuple[float, float] = (0.0, 0.0)
    scale: str | None = None
    null: float | None = 0.0

    def as_dict(self) -> dict:
        """JSON form (``null``: None when not applicable and also for ``math.inf``, which JSON lacks;
        ``null_is_infinite`` tells the two apart)."""
        inf = self.null is not None and math.isinf(self.null)
        return {"name": self.name, "unit": self.unit, "lower": self.lower, "upper": self.upper,
                "initial": self.initial, "per_joint": self.per_joint, "description": self.description,
                "null": None if (self.null is None or inf) else float(self.null), "null_is_infinite": bool(inf)}


class Effect:
    """Base class of every effect. Subclass it, set the class attributes, implement hooks.

    Construct with the joints it acts on (default: all joints of the model) and parameter
    values: a number (same on every joint), a ``{joint: value}`` mapping, or a sequence in
    ``joints`` order. Missing parameters take ``Param.initial``.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    signature: ClassVar[str] = ""
    """The residual signature the effect leaves when it is missing from the model (words)."""
    params: ClassVar[tuple[Param, ...]] = ()
    kind: ClassVar[str] = "user"
    """friction | body | actuator | sensor | transmission | user (for grouping only)."""
    linear: ClassVar[bool] = False
    """True when the residual is linear in the parameters (fit is one least-squares step)."""
    needs_command: ClassVar[bool | None] = None
    """True for an effect between the torque command and the joint (lag, delay, saturation): invisible when the
    log's torque column is *measured* torque (sidecar ``torque_source``). ``None``: true for kind "actuator"."""
    shareable: ClassVar[tuple[str, ...]] = ()
    """Per-joint parameters that may also be fitted as one value shared by all the effect's joints
    (:meth:`sharing`): e.g. a lag's time constant when the drives are alike. ``diagnose`` tries both and
    keeps the one the evidence (delta BIC) prefers."""
    identifiability: ClassVar[tuple[tuple[tuple[str, float], ...], ...]] = ()
    """Groups of *shared* parameters whose Jacobian columns the fitter compares to find the ones the
    data do not constrain: ``((("mass_kg", 1.0), ("first_moment_x_kgm", 0.1), ...),)`` -- each
    column multiplied by its factor (a unit conversion making the columns comparable). See
    :meth:`comparable_columns`."""

    def __init__(self, joints: Sequence[str] | None = None, **values: Any):
        if not self.name:
            raise TypeError(f"{type(self).__name__} must set the class attribute 'name'")
        self.joints = tuple(joints) if joints is not None else None
        known = {p.name for p in self.params}
        unknown = set(values) - known
        if unknown:
            raise ValueError(f"effect {self.name!r}: unknown parameter(s) {sorted(unknown)}; "
                             f"parameters are {sorted(known)}")
        self._raw = dict(values)
        self.values: dict[str, Any] = {}
        self.shared: frozenset[str] = frozenset()
        """Per-joint parameters fitted as one value on all joints (see :meth:`sharing`)."""
        if self.joints is not None:
            self._resolve(self.joints)

    # ------------------------------------------------------------------ parameters
    def bind(self, joints: Sequence[str]) -> "Effect":
        """Resolve the joint list against a model's joints (in place); returns self."""
        if self.joints is None:
            self.joints = tuple(joints)
        bad = [j for j in self.joints if j not in joints]
        if bad:
            raise ValueError(f"effect {self.name!r}: unknown joint(s) {bad}; the model's joints are {list(joints)}")
        self._resolve(self.joints)
        return self

    def _resolve(self, joints: Sequence[str]) -> None:
        self.values = {}
        for p in self.params:
            raw = self._raw.get(p.name, self.values.get(p.name, p.initial))
            if p.per_joint:
                if isinstance(raw, Mapping):
                    arr = np.array([float(raw.get(j, p.initial)) for j in joints])
                    extra = set(raw) - set(joints)
                    if extra:
                        raise ValueError(f"effect {self.name!r}: parameter {p.name} names joint(s) {sorted(extra)} "
                                         f"not among its joints {list(joints)}")
                elif np.ndim(raw) == 0:
                    arr = np.full(len(joints), float(raw))
                else:
                    arr = np.asarray(raw, dtype=float).reshape(-1)
                    if arr.shape != (len(joints),):
                        raise ValueError(f"effect {self.name!r}: parameter {p.name} needs {len(joints)} values")
            else:
                if np.ndim(raw) != 0:
                    raise ValueError(f"effect {self.name!r}: parameter {p.name} is shared by all joints: one number")
                arr = float(raw)
            vals = np.atleast_1d(arr)
            if not np.all(np.isfinite(vals)):
                raise ValueError(f"effect {self.name!r}: parameter {p.name} must be finite, got {arr!r}")
            if np.any(vals < p.lower - 1e-12) or np.any(vals > p.upper + 1e-12):
                raise ValueError(f"effect {self.name!r}: parameter {p.name} = {arr!r} [{p.unit}] outside its bounds "
                                 f"[{p.lower}, {p.upper}]")
            self.values[p.name] = arr

    def sharing(self, names: Sequence[str] | None = None) -> "Effect":
        """A copy whose per-joint parameters ``names`` (default :attr:`shareable`) are fitted as one value shared
        by all its joints: one position in :meth:`theta`, the same value on every joint in :attr:`values`."""
        names = tuple(self.shareable if names is None else names)
        bad = [n for n in names if n not in {p.name for p in self.params if p.per_joint}]
        if bad:
            raise ValueError(f"effect {self.name!r}: only per-joint parameters can be shared, not {bad}")
        new = copy.copy(self)
        new.shared = frozenset(names)
        if self.joints is not None:
            new.values = {k: (np.full(len(self.joints), float(np.mean(v))) if k in new.shared else v)
                          for k, v in self.values.items()}
        return new

    def value_joints(self, p: Param) -> list[str | None]:
        """The joints of ``p``'s positions in :meth:`theta`: every joint for a per-joint parameter, ``[None]`` for
        a shared one (or a per-joint one in :attr:`shared`)."""
        return list(self.joints) if p.per_joint and p.name not in self.shared else [None]

    def theta(self) -> np.ndarray:
        """All parameters as one vector (per-joint parameters joint by joint, in ``params`` order)."""
        if not self.params:
            return np.zeros(0)
        return np.concatenate([np.atleast_1d(self.values[p.name])[:len(self.value_joints(p))] for p in self.params])

    def theta_names(self) -> list[str]:
        out = []
        for p in self.params:
            out += [p.name if j is None else f"{p.name}[{j}]" for j in self.value_joints(p)]
        return out

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = [], []
        for p in self.params:
            n = len(self.value_joints(p))
            lo += [p.lower] * n
            hi += [p.upper] * n
        return np.array(lo), np.array(hi)

    def unpack(self, theta: np.ndarray) -> dict[str, Any]:
        """Parameter dict from a vector laid out as :meth:`theta` (a shared per-joint parameter is repeated on every
        joint)."""
        out, k = {}, 0
        for p in self.params:
            if p.per_joint and p.name in self.shared:
                out[p.name] = np.full(len(self.joints), float(theta[k]))
                k += 1
            elif p.per_joint:
                n = len(self.joints)
                out[p.name] = np.asarray(theta[k:k + n], dtype=float)
                k += n
            else:
                out[p.name] = float(theta[k])
                k += 1
        return out

    def with_values(self, values: Mapping[str, Any]) -> "Effect":
        """A copy with new parameter values (same joints)."""
        new = copy.copy(self)
        new._raw = {k: (np.array(v) if np.ndim(v) else float(v)) for k, v in values.items()}
        new.values = {}
        new._resolve(self.joints)
        return new

    def to_dict(self) -> dict:
        """JSON form used by the model file: ``{"effect", "joints", "params": {name: {joint: value}}}``."""
        params = {}
        for p in self.params:
            v = self.values[p.name]
            params[p.name] = {j: float(x) for j, x in zip(self.joints, v)} if p.per_joint else float(v)
        out = {"effect": self.name, "joints": list(self.joints), "params": params}
        if self.shared:
            out["shared"] = sorted(self.shared)
        return out

    def comparable_columns(self) -> list[tuple[list[int], list[float]]]:
        """Groups of positions in :meth:`theta` whose Jacobian columns are comparable, with a factor per
        column: ``[(indices, factors), ...]``. A per-joint parameter forms one group over its joints
        (factors 1); the shared parameters of one :attr:`identifiability` group form one group with
        its factors; any other shared parameter is a group of its own.

        The rule for a fitter: column ``c`` of a group is not identifiable when
        ``|J_c| f_c <= rel * max_k |J_k| f_k`` (or ``|J_c| == 0``).
        """
        pos, k = {}, 0
        for p in self.params:
            n = len(self.value_joints(p))
            pos[p.name] = list(range(k, k + n))
            k += n
        out, grouped = [], set()
        for grp in self.identifiability:
            idx, fac = [], []
            for name, f in grp:
                if name not in pos or len(pos[name]) != 1:
                    raise ValueError(f"effect {self.name!r}: identifiability group names {name!r}, "
                                     "which is not a shared parameter")
                idx += pos[name]
                fac.append(float(f))
                grouped.add(name)
            out.append((idx, fac))
        for p in self.params:
            if p.name not in grouped:
                out.append((pos[p.name], [1.0] * len(pos[p.name])))
        return sorted(out, key=lambda g: g[0][0])

    def idx(self, ctx) -> np.ndarray:
        """Indices of this effect's joints among the model's joints."""
        return ctx.joint_index(self.joints)

    def on_own_joints(self, ctx, columns, like: np.ndarray) -> np.ndarray:
        """An array shaped like ``like``: ``columns`` in this effect's joints' columns, 0 elsewhere."""
        out = np.zeros_like(like)
        out[:, self.idx(ctx)] = columns
        return out

    def __repr__(self) -> str:
        return f"{type(self).__name__}(joints={self.joints}, {self.values})"

    @classmethod
    def default_joints(cls, ctx) -> list[str]:
        """The joints the effect acts on when none are given (default: all the model's joints).

        Override it for effects that only make sense on some joints (the grasp effects: the pads).
        """
        return list(ctx.joints)

    @classmethod
    def on_model(cls, ctx, joints: Sequence[str] | None = None, **values) -> "Effect":
        """An instance bound to a model: on ``joints``, else on :meth:`default_joints`."""
        return cls(joints=list(joints) if joints else cls.default_joints(ctx), **values).bind(ctx.joints)

    # ------------------------------------------------------------------ hooks (defaults)
    def has_hook(self, hook: str) -> bool:
        return getattr(type(self), hook) is not getattr(Effect, hook)

    def passive_torque(self, q, qd, ctx, p):  # pragma: no cover - default is "none"
        return None

    def friction(self, ctx, p) -> dict[str, np.ndarray]:
        return {}

    def id_torque(self, b, p):
        if self.has_hook("passive_torque"):
            return -np.asarray(self.passive_torque(b.q, b.qd, b.ctx, p))
        return None

    def friction_bound(self, m, d, ctx, p) -> np.ndarray:  # pragma: no cover - default is "none"
        """Extra dry-friction bound [N m] per model joint for the next physics step (simulation)."""
        return None

    def actuator_init(self, ctx, p, u0: np.ndarray):
        return None

    def actuator_step(self, state, u: np.ndarray, ctx, p) -> np.ndarray:
        return u

    def id_actuator(self, u: np.ndarray, b, p) -> np.ndarray:
        if self.has_hook("held_actuator"):
            return self.held_actuator(u, b.ctx.dt, b.ctx, p)
        return u

    def held_actuator(self, u: np.ndarray, dt: float, ctx, p) -> np.ndarray:  # pragma: no cover - default "none"
        """Command history ``u`` ``(n, n_joints)``, each row held for ``dt`` [s] -> the mean applied torque over each
        step [N m]: exact for a zero-order-hold command (the residual calls it on a sub-sample grid)."""
        return u

    def id_model_scale(self, b, p):  # pragma: no cover - default is "none"
        """Per-joint factor ``(n_joints,)`` on the model's whole torque in the residual (its command-side view of a
        gain between command and joint: ``u = tau_model / k``); ``None`` for none."""
        return None

    def sense(self, q_true: np.ndarray, ctx, p) -> np.ndarray:
        return q_true

    def id_shift(self, b, p):
        return None

    def dry_friction(self, b, p):
        """Dry friction in the residual: ``(torque while sliding, bound at rest)``, both ``(n, n_joints)``.

        At samples where the joint is at rest (``|qd| < STICK_VELOCITY_RAD_S``) the friction torque
        is any value within +-bound (stiction), so the residual there is only the part of the
        torque imbalance that exceeds the bound.
        """
        return None

    def edit_spec(self, spec, ctx, p) -> None:
        return None

    def initial_guess(self, b, p0: dict) -> dict:
        """Starting values for a fit on the residual bundle ``b`` (default: ``Param.initial``)."""
        return p0

    # -------------------------------------------------------------------- helpers
    @classmethod
    def describe(cls) -> dict:
        return {"name": cls.name, "kind": cls.kind, "description": cls.description, "signature": cls.signature,
                "linear_in_parameters": cls.linear, "parameters": [p.as_dict() for p in cls.params]}

    def scatter(self, ctx, values, like) -> np.ndarray:
        """Place per-effect-joint ``values`` into a zero array shaped ``like`` (last axis = model joints)."""
        out = np.zeros(np.shape(like))
        out[..., self.idx(ctx)] = values
        return out


# ---------------------------------------------------------------------- per-step hook chains
# One definition of how a model's effects combine at a simulation step, shared by the
# identification plant (identify.sim.Plant) and the environment (identified_physics); the
# compiled kernel mirrors sensed_by/actuated_by operation for operation.
def sensed_by(effects: Sequence[Effect], q_true: np.ndarray, ctx) -> np.ndarray:
    """The measured position: ``q_true`` through every effect's ``sense`` hook, in model order."""
    q = q_true
    for e in effects:
        q = e.sense(q, ctx, e.values)
    return q


def actuated_by(effects: Sequence[Effect], states: Sequence, u: np.ndarray, ctx) -> np.ndarray:
    """The applied torque: the command ``u`` through every ``actuator_step`` (with its state), in order."""
    a = u
    for e, st in zip(effects, states):
        a = e.actuator_step(st, a, ctx, e.values)
    return a


def passive_torque_of(effects: Sequence[Effect], q: np.ndarray, qd: np.ndarray, ctx) -> np.ndarray:
    """Sum of the effects' ``passive_torque`` on the model's joints [N m]."""
    tot = np.zeros(ctx.n_joints)
    for e in effects:
        tot += e.passive_torque(q, qd, ctx, e.values)
    return tot


def add_friction_bounds(effects: Sequence[Effect], m, d, ctx, dofs) -> None:
    """Add each effect's ``friction_bound`` to ``m.dof_frictionloss[dofs]`` (one effect at a time)."""
    for e in effects:
        m.dof_frictionloss[dofs] += e.friction_bound(m, d, ctx, e.values)


EFFECTS: dict[str, type[Effect]] = {}
"""Registered effect classes by name (the library plus registered user effects)."""


def register_effect(cls: type[Effect]) -> type[Effect]:
    """Register an effect class by its ``name`` (usable as a decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, Effect)):
        raise TypeError("register_effect needs a subclass of huminitive_env.identify.Effect")
    if not cls.name or not cls.name.replace("_", "").isalnum():
        raise ValueError(f"effect name must be a non-empty identifier, got {cls.name!r}")
    names = [p.name for p in cls.params]
    if len(set(names)) != len(names):
        raise ValueError(f"effect {cls.name!r}: parameter names repeat")
    for p in cls.params:
        if not (p.lower <= p.initial <= p.upper and p.lower < p.upper):
            raise ValueError(f"effect {cls.name!r}: parameter {p.name}: need lower <= initial <= upper, lower < upper")
    EFFECTS[cls.name] = cls
    return cls


def get_effect(name: str) -> type[Effect]:
    try:
        return EFFECTS[name]
    except KeyError:
        raise ValueError(f"unknown effect {name!r}; the library has {sorted(EFFECTS)} "
                         "(register your own with register_effect or --plugin FILE.py)") from None


_PLUGINS: dict[str, Any] = {}
_PLUGIN_PREFIX = "huminitive_user_effects_"


def is_plugin_effect(cls: type[Effect]) -> bool:
    """True for an effect class defined in a file loaded with :func:`load_plugin` (``--plugin``)."""
    return str(getattr(cls, "__module__", "")).startswith(_PLUGIN_PREFIX)


def load_plugin(path: str | Path):
    """Import a Python file that defines and registers (``@register_effect``) user effects.

    Effect subclasses defined in the file are registered even without the decorator.
    """
    path = Path(path).resolve()
    if str(path) in _PLUGINS:
        return _PLUGINS[str(path)]
    if not path.is_file():
        raise FileNotFoundError(f"effect plugin not found: {path}")
    mod_name = f"{_PLUGIN_PREFIX}{len(_PLUGINS)}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    spec.loader.exec_module(module)
    for obj in vars(module).values():
        if isinstance(obj, type) and issubclass(obj, Effect) and obj is not Effect and obj.name \
                and obj.name not in EFFECTS:
            register_effect(obj)
    _PLUGINS[str(path)] = module
    return module


def effect_table(names: Iterable[str] | None = None) -> list[dict]:
    return [EFFECTS[n].describe() for n in (names or EFFECTS)]


# =====================================================================================
# Friction
# =====================================================================================
@register_effect
class Coulomb(Effect):
    name = "coulomb"
    kind = "friction"
    linear = True
    description = ("Kinetic (Coulomb) joint friction tau = -F_c sign(qd): a constant torque opposing motion; "
                   "in the simulation it also holds the joint at rest below F_c (stiction).")
    signature = ("A torque step of size 2 F_c at every velocity reversal; residual ~ sign(qd): constant magnitude at "
                 "any speed, sign follows the velocity; concentrated share of error at low |qd| and reversals.")
    params = (Param("torque_nm", "N m", 0.0, 50.0, 0.05, "Coulomb friction torque F_c", truth=(0.06, 0.12),
                    scale="torque"),)

    def friction(self, ctx, p):
        return {"coulomb_nm": self.scatter(ctx, p["torque_nm"], ctx.zeros())}

    def dry_friction(self, b, p):
        i = self.idx(b.ctx)
        moving, bound = np.zeros_like(b.qd), np.zeros_like(b.qd)
        moving[:, i] = p["torque_nm"] * np.sign(b.qd[:, i])
        bound[:, i] = p["torque_nm"]
        return moving, bound


@register_effect
class Viscous(Effect):
    name = "viscous"
    kind = "friction"
    linear = True
    description = "Viscous joint friction tau = -f qd (bearing/lubricant drag, motor back-EMF damping)."
    signature = "Residual proportional to joint velocity: grows linearly with |qd|, largest at high speed, zero at rest."
    params = (Param("coeff_nms_per_rad", "N m s/rad", 0.0, 100.0, 0.01, "viscous coefficient f",
                    truth=(0.1, 0.2), scale="damping"),)

    def friction(self, ctx, p):
        return {"viscous_nms_per_rad": self.scatter(ctx, p["coeff_nms_per_rad"], ctx.zeros())}

    def id_torque(self, b, p):
        i = self.idx(b.ctx)
        return self.on_own_joints(b.ctx, p["coeff_nms_per_rad"] * b.qd[:, i], b.qd)


@register_effect
class Stribeck(Effect):
    name = "stribeck"
    kind = "friction"
    description = ("The Stribeck part of the paper's friction law (eq. 4): extra static friction "
                   "(tau_brk - tau_c) exp(-c_tr |qd|) sign(qd) that decays with speed, on top of Coulomb friction. "
                   "With the coulomb and viscous effects it is the full Simscape/paper law.")
    signature = ("Residual ~ sign(qd) with a magnitude that decays with |qd| over 1/c_tr: largest just after "
                 "reversals and at low speed, near zero at high speed.")
    params = (
        Param("peak_nm", "N m", 0.0, 50.0, 0.05, "breakaway minus Coulomb torque tau_brk - tau_c",
              truth=(0.08, 0.15), scale="torque"),
        Param("decay_s_per_rad", "s/rad", 0.5, 200.0, 5.0, "Stribeck decay coefficient c_tr", truth=(4.0, 8.0),
              null=None),
    )

    def friction(self, ctx, p):
        return {"stribeck_peak_nm": self.scatter(ctx, p["peak_nm"], ctx.zeros()),
                "stribeck_decay_s_per_rad": self.scatter(ctx, p["decay_s_per_rad"], ctx.zeros())}

    def dry_friction(self, b, p):
        i = self.idx(b.ctx)
        moving, bound = np.zeros_like(b.qd), np.zeros_like(b.qd)
        w = b.qd[:, i]
        moving[:, i] = p["peak_nm"] * np.exp(-p["decay_s_per_rad"] * np.abs(w)) * np.sign(w)
        bound[:, i] = p["peak_nm"]
        return moving, bound


# =====================================================================================
# Bodies: mass and inertia
# =====================================================================================
POINT_INERTIA_KGM2 = 1e-12
"""Rotational inertia [kg m^2] of the point masses the body effects add (MuJoCo needs one > 0)."""


def _point_mass(spec, body_name: str, pos, mass: float, name: str) -> None:
    """A point mass: a child body of ``body_name`` at ``pos`` (its frame) with an explicit inertial
    (``mass``, diagonal inertia :data:`POINT_INERTIA_KGM2`) and no geom.

    A body of its own with an explicit inertial, so that it counts whatever the MJCF's
    ``inertiafromgeom`` setting and whether the parent has an explicit ``<inertial>`` (URDF
    conversions: a geom added to such a body would be ignored), also after :meth:`Model.to_mjcf`.
    """
    if mass == 0.0:
        return
    parent = spec.body(body_name)
    if parent is None:
        raise ValueError(f"body {body_name!r} is not in the MJCF being edited")
    # ipos/iquat explicitly: MjSpec leaves them undefined (NaN), which the compiler does not read as 0
    b = parent.add_body(name=name, pos=[float(x) for x in pos], quat=[1.0, 0.0, 0.0, 0.0], ipos=[0.0, 0.0, 0.0],
                        iquat=[1.0, 0.0, 0.0, 0.0], mass=float(mass), inertia=[POINT_INERTIA_KGM2] * 3)
    b.explicitinertial = True


FIRST_MOMENTS = ("first_moment_x_kgm", "first_moment_y_kgm", "first_moment_z_kgm")
"""The payload's first-moment parameters (x, y, z in the payload body's frame)."""


@register_effect
class Payload(Effect):
    """A point payload: mass ``m`` and first moment ``h = m c`` about the payload body's origin.

    The payload body is the model's :attr:`~huminitive_env.identify.model.ModelContext.payload_body`:
    the body of the deepest identified joint, or the one named by ``Model(payload_body=...)``
    (model file key ``payload_body``, CLI ``--payload-body``). ``(m, h)`` are the standard linear
    payload parameters: the inverse-dynamics torque is linear in them, plus the point mass's own
    rotational inertia about the body origin, ``m (|c|^2 1 - c c^T) = (|h|^2 1 - h h^T) / m``, which
    the residual includes exactly through precomputed inertia columns (:meth:`inertia_regressor`):
    without it a payload far from the body origin (1.7 kg at 0.27 m: 0.13 kg m^2) biased the split
    between ``m`` and ``h`` and lost to a per-link mass error on independent data. The simulation
    (``edit_spec``) adds the point mass ``m`` at ``c = h / m``.

    Not every component is visible on every robot: e.g. a single hinge sees only the first
    moment perpendicular to its axis (and the mass only through a lever arm between the axis
    and the body origin). Regressor columns below :attr:`invisible_rel` of the group's largest
    (after :attr:`identifiability` scaling) are rounding, not physics, and are set exactly to
    zero, so the fit reports those parameters unidentifiable.
    """

    name = "payload"
    kind = "body"
    linear = False  # linear in (m, h) up to the point mass's own inertia |h|^2 / m (included exactly)
    description = ("A point payload on the payload body (the deepest identified joint's body, or --payload-body): "
                   "mass m and first moment h = m c (c its centre of mass in the body's frame), the linear payload "
                   "parameters; an unmodelled or mis-weighed tool or load.")
    signature = ("Residual ~ the payload's gravity and inertia torque: position dependent (follows the payload's "
                 "lever arm), on every joint that lifts it, largest at high load and high acceleration.")
    params = (
        Param("mass_kg", "kg", -5.0, 20.0, 0.0, "payload mass error m (measured minus modelled)",
              per_joint=False, truth=(0.2, 0.5)),
    ) + tuple(
        Param(n, "kg m", -10.0, 10.0, 0.0, f"payload first moment m c_{ax} about the payload body's origin "
              "(its frame)", per_joint=False, truth=(-0.01, 0.01))
        for n, ax in zip(FIRST_MOMENTS, "xyz"))
    difference_step_m = 0.1
    """Offset s of the unit masses whose central difference gives the first-moment columns [m]."""
    length_scale_m = 0.1
    """A typical lever of the payload [m]: 1 kg m of first moment counts like 1 / 0.1 m = 10 kg of mass
    when the columns' strengths are compared (:attr:`identifiability`)."""
    identifiability = ((("mass_kg", 1.0), (FIRST_MOMENTS[0], length_scale_m), (FIRST_MOMENTS[1], length_scale_m),
                        (FIRST_MOMENTS[2], length_scale_m)),)
    """Groups of shared parameters whose Jacobian columns are comparable after multiplying each column
    by the factor given (here: first-moment columns times a length, giving N m per kg like the mass
    column): a column far below the group's largest scaled column is not identifiable."""
    inertia_step_kgm2 = 0.01
    """Size of the inertia edits behind :meth:`inertia_regressor` [kg m^2]."""
    min_mass_for_inertia_kg = 1e-3
    """Below this mass the point mass's own inertia ``|h|^2 / m`` is left out (it is undefined at m = 0)."""
    invisible_rel = 1e-7
    """Regressor columns whose scaled norm is below this fraction of the group's largest are rounding
    (a component the robot cannot see) and are set exactly to zero."""

    def edit_spec(self, spec, ctx, p):
        m = float(p["mass_kg"])
        h = np.array([float(p[n]) for n in FIRST_MOMENTS])
        if m < 0 or (m <= 0 and np.any(h != 0)):
            raise ValueError(f"payload: a negative payload cannot be simulated (mass_kg = {m:g}, first moment "
                             f"{h.tolist()} kg m): the simulation adds a point mass m > 0 at c = h / m; a negative "
                             "value is a mass error of the nominal (remove that mass from the MJCF instead)")
        if m == 0.0:
            return
        _point_mass(spec, ctx.payload_body, h / m, m, f"identify_payload_{id(self)}")

    def regressor(self, b) -> np.ndarray:
        """``(n, n_joints, 4)``: the torque per unit of ``mass_kg`` and of each first moment, exact up to
        rounding, from edited models (:meth:`Bundle.id_delta`): the mass column is the difference of
        2 kg and 1 kg at the body origin, each first-moment column the central difference of 1 kg at
        ``+s e_k`` and ``-s e_k`` divided by ``2 s`` (second moments are even in ``s`` and cancel).
        Only differences of edited models enter, so the bare model's own inverse pass (and the point
        masses' regularising inertia) cancels exactly."""
        body = b.ctx.payload_body
        s = self.difference_step_m
        key = ("payload_regressor", body, s)
        if key not in b._cache:
            def delta(pos, mass=1.0):
                pos = tuple(float(x) for x in pos)

                def edit(spec):
                    _point_mass(spec, body, pos, mass, "identify_payload_unit")

                return b.id_delta(("payload", body, pos, mass), edit)

            origin = (0.0, 0.0, 0.0)
            cols = [delta(origin, 2.0) - delta(origin, 1.0)]
            for k in range(3):
                e = np.zeros(3)
                e[k] = s
                cols.append((delta(e) - delta(-e)) / (2 * s))
            Y = np.stack(cols, axis=-1)
            scale = np.array([w for _, w in self.identifiability[0]])
            norms = np.linalg.norm(Y.reshape(-1, 4), axis=0) * scale
            Y[..., norms <= self.invisible_rel * norms.max()] = 0.0
            b._cache[key] = Y
        return b._cache[key]

    start_mass_kg = 0.05
    """Where the fit starts the mass: a little above zero, so that a mass seen only through the payload's own
    inertia (on an axis through the body origin) has a gradient once the first moment is fitted."""

    def initial_guess(self, b, p0: dict) -> dict:
        p = dict(p0)
        if float(p.get("mass_kg", 0.0)) == 0.0:
            p["mass_kg"] = self.start_mass_kg
        return p

    def inertia_regressor(self, b) -> np.ndarray:
        """``(n, n_joints, 6)``: the torque per unit of the payload's rotational inertia about the body origin,
        components ``(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)`` in the body frame, exact (inverse dynamics is linear in the
        inertia): from a unit mass at the origin with inertias ``diag(1,1,0)``, ``diag(1,0,1)``, ``diag(0,1,1)``
        and three with one off-diagonal pair (all physical, plus a small isotropic part that cancels), times
        :attr:`inertia_step_kgm2`."""
        body = b.ctx.payload_body
        a = self.inertia_step_kgm2
        key = ("payload_inertia_regressor", body, a)
        if key not in b._cache:
            eps = 0.1 * a

            def delta(full):
                full = tuple(float(x) for x in full)

                def edit(spec):
                    parent = spec.body(body)
                    bb = parent.add_body(name="identify_payload_inertia", pos=[0.0, 0.0, 0.0],
                                         quat=[1.0, 0.0, 0.0, 0.0], ipos=[0.0, 0.0, 0.0], iquat=[1.0, 0.0, 0.0, 0.0],
                                         mass=1.0, fullinertia=list(full))
                    bb.explicitinertial = True

                return b.id_delta(("payload_inertia", body, full), edit)

            ref = delta((eps, eps, eps, 0.0, 0.0, 0.0))
            d = lambda xx, yy, zz, xy=0.0, xz=0.0, yz=0.0: (delta((a * xx + eps, a * yy + eps, a * zz + eps,  # noqa
                                                                   a * xy, a * xz, a * yz)) - ref) / a
            y110, y101, y011 = d(1, 1, 0), d(1, 0, 1), d(0, 1, 1)
            zxx, zyy, zzz = (y110 + y101 - y011) / 2, (y110 + y011 - y101) / 2, (y101 + y011 - y110) / 2
            zxy = d(1, 1, 2, xy=1) - zxx - zyy - 2 * zzz
            zxz = d(1, 2, 1, xz=1) - zxx - 2 * zyy - zzz
            zyz = d(2, 1, 1, yz=1) - 2 * zxx - zyy - zzz
            b._cache[key] = np.stack([zxx, zyy, zzz, zxy, zxz, zyz], axis=-1)
        return b._cache[key]

    def id_torque(self, b, p):
        Y = self.regressor(b)
        m = float(p["mass_kg"])
        h = np.array([float(p[n]) for n in FIRST_MOMENTS])
        out = Y @ np.concatenate([[m], h])
        if m > self.min_mass_for_inertia_kg and np.any(h != 0.0):
            # the point mass's own rotational inertia about the body origin, m (|c|^2 1 - c c^T) = (|h|^2 1 - h h^T) / m
            # (exact for a point mass; non-linear in (m, h) but cheap: the inertia columns are precomputed)
            I = (np.dot(h, h) * np.eye(3) - np.outer(h, h)) / m
            out = out + self.inertia_regressor(b) @ np.array([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])
        return out


@register_effect
class LinkMass(Effect):
    name = "link_mass"
    kind = "body"
    linear = True
    description = ("Relative error of a link's mass and rotational inertia (COM kept): the body moved by each "
                   "listed joint is (1 + error) times as heavy as modelled.")
    signature = "Residual ~ that link's gravity and inertia torque: position and acceleration dependent."
    params = (Param("mass_error_frac", "-", -0.9, 5.0, 0.0, "relative mass error of the joint's child link",
                    truth=(0.2, 0.4)),)

    def edit_spec(self, spec, ctx, p):
        for j, e in zip(self.joints, p["mass_error_frac"]):
            _scale_body(spec, ctx, ctx.joint_body[j], 1.0 + float(e))

    def id_torque(self, b, p):
        out = np.zeros_like(b.qd)
        for j, e in zip(self.joints, p["mass_error_frac"]):
            body = b.ctx.joint_body[j]

            def edit(spec, body=body):
                _scale_body(spec, b.ctx, body, 2.0)

            out += e * b.id_delta(("link_mass", body), edit)
        return out


def _scale_body(spec, ctx, body_name: str, factor: float) -> None:
    """Scale a body's mass and rotational inertia by ``factor`` (COM kept), in the spec."""
    b = spec.body(body_name)
    ifg = spec.compiler.inertiafromgeom
    from_geoms = ifg == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_TRUE or (
        ifg == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_AUTO and not b.explicitinertial)
    if from_geoms:
        for g in b.geoms:
            mass = float(g.mass)
            if math.isfinite(mass) and mass > 0:
                g.mass = mass * factor
            elif not math.isfinite(mass) or mass < 0:
                g.density = float(g.density) * factor
    else:
        b.mass = float(b.mass) * factor
        b.inertia = np.asarray(b.inertia, float) * factor
        fi = np.asarray(b.fullinertia, float)
        if np.all(np.isfinite(fi)):
            b.fullinertia = fi * factor


@register_effect
class Armature(Effect):
    name = "armature"
    kind = "body"
    linear = True
    description = "Reflected rotor inertia of the joint's motor and gearbox (MuJoCo dof_armature)."
    signature = ("Residual ~ the joint's own acceleration (J qdd): in phase with qdd, position independent, "
                 "largest at high acceleration, zero at constant speed.")
    params = (Param("inertia_kgm2", "kg m^2", 0.0, 10.0, 0.0, "armature (rotor) inertia",
                    truth=(0.3, 0.6), scale="inertia"),)

    def edit_spec(self, spec, ctx, p):
        for j, a in zip(self.joints, p["inertia_kgm2"]):
            spec.joint(j).armature = float(spec.joint(j).armature + a)

    def id_torque(self, b, p):
        i = self.idx(b.ctx)
        return self.on_own_joints(b.ctx, p["inertia_kgm2"] * b.qdd[:, i], b.qd)


# =====================================================================================
# Actuators
# =====================================================================================
@register_effect
class ActuatorLag(Effect):
    name = "lag"
    kind = "actuator"
    description = ("First-order lag between commanded and applied torque (current loop / motor electrical time "
                   "constant): T d(tau_applied)/dt + tau_applied = tau_cmd; the residual discretises it exactly for "
                   "a held command, the simulation by backward Euler at its physics step.")
    signature = ("Residual ~ -T d(tau_cmd)/dt: leads the command, largest where the command changes fast; "
                 "attenuates fast command content (unlike a pure delay).")
    params = (Param("time_constant_s", "s", 0.0, 0.5, 0.005, "time constant T", truth=(0.008, 0.02)),)
    shareable = ("time_constant_s",)

    @staticmethod
    def _zoh(dt, T):
        """Exact discretisation of the lag for an input held over ``dt``: ``phi = exp(-dt/T)`` advances the state
        (``y' = phi y + (1 - phi) u``), and the mean output over the step is ``u + (y - u) c``,
        ``c = (1 - phi) T / dt`` (T = 0: no lag, phi = c = 0)."""
        T = np.maximum(np.asarray(T, float), 0.0)
        r = dt / np.maximum(T, 1e-300)
        phi = np.where(T > 0, np.exp(-np.minimum(r, 700.0)), 0.0)
        c = np.where(T > 0, -np.expm1(-np.minimum(r, 700.0)) / r, 0.0)
        return phi, c

    def _alpha(self, ctx, p):
        return ctx.dt / (p["time_constant_s"] + ctx.dt)

    def actuator_init(self, ctx, p, u0):
        return {"y": np.array(u0, dtype=float)[self.idx(ctx)].copy(), "a": self._alpha(ctx, p)}

    def actuator_step(self, state, u, ctx, p):
        # per physics step (the simulation steps actuators at its physics step, far below T): backward Euler, as
        # the compiled kernel of the environments does
        i = self.idx(ctx)
        y = state["y"]
        y += state["a"] * (u[i] - y)
        out = u.copy()
        out[i] = y
        return out

    def held_actuator(self, u, dt, ctx, p):
        from scipy.signal import lfilter

        i = self.idx(ctx)
        out = u.copy()
        phis, cs = self._zoh(dt, np.broadcast_to(p["time_constant_s"], (len(i),)))
        for col, phi, c in zip(i, phis, cs):
            x = u[:, col]
            # y[k] = state at the start of step k, primed at steady state (y[0] = x[0])
            y, _ = lfilter([0.0, 1.0 - phi], [1.0, -phi], x, zi=[x[0]])
            out[:, col] = x + (y - x) * c
        return out


@register_effect
class InputDelay(Effect):
    name = "delay"
    kind = "actuator"
    description = ("Pure time delay between command and applied torque (bus/communication latency), shared by "
                   "all listed joints; fractional delays interpolate linearly between samples.")
    signature = ("Residual ~ tau_cmd(t) - tau_cmd(t - d): like a lag at low frequency, but no attenuation; "
                 "same delay on every joint.")
    params = (Param("delay_s", "s", 0.0, 0.2, 0.004, "delay d", per_joint=False, truth=(0.008, 0.016)),)

    def actuator_init(self, ctx, p, u0):
        n = int(math.floor(p["delay_s"] / ctx.dt)) + 2
        return {"buf": np.tile(np.asarray(u0, float), (n, 1)), "k": 0}

    def actuator_step(self, state, u, ctx, p):
        buf = state["buf"]
        n = len(buf)
        k = state["k"]
        buf[k % n] = u
        s = p["delay_s"] / ctx.dt
        m = int(math.floor(s))
        f = s - m
        a = buf[(k - m) % n]
        c = buf[(k - m - 1) % n]
        state["k"] = k + 1
        i = self.idx(ctx)
        out = u.copy()
        out[i] = ((1.0 - f) * a + f * c)[i]
        return out

    def held_actuator(self, u, dt, ctx, p):
        # linear interpolation between held steps is the exact step mean of the delayed held command
        i = self.idx(ctx)
        s = p["delay_s"] / dt
        m = int(math.floor(s))
        f = s - m
        n = len(u)
        k = np.arange(n)
        a = u[np.clip(k - m, 0, n - 1)]
        c = u[np.clip(k - m - 1, 0, n - 1)]
        out = u.copy()
        out[:, i] = ((1.0 - f) * a + f * c)[:, i]
        return out


@register_effect
class TorqueSaturation(Effect):
    name = "saturation"
    kind = "actuator"
    description = "The drive cannot deliver more than +-L: tau_applied = clip(tau_cmd, -L, L) (per joint)."
    signature = ("Residual zero while |tau_cmd| < L and ~ tau_cmd - L sign(tau_cmd) beyond: only at the largest "
                 "commands (high load), sign of the command.")
    params = (Param("limit_nm", "N m", 0.01, 1000.0, 1000.0, "torque limit L", truth=(0.8, 0.9), scale="command",
                    null=math.inf),)
    memoryless = True
    """Its output depends on the present command only: a held command needs no finer grid (``held_actuator``)."""

    def actuator_step(self, state, u, ctx, p):
        i = self.idx(ctx)
        out = u.copy()
        out[i] = np.clip(u[i], -p["limit_nm"], p["limit_nm"])
        return out

    def held_actuator(self, u, dt, ctx, p):
        i = self.idx(ctx)
        out = u.copy()
        out[:, i] = np.clip(u[:, i], -p["limit_nm"], p["limit_nm"])
        return out

    def initial_guess(self, b, p0):
        """Per joint: a grid over fractions of the peak command, then a bounded 1-D minimisation
        around the best (the residual's gradient in L is zero above max |u| and kinked below)."""
        from scipy.optimize import minimize_scalar

        i = list(self.idx(b.ctx))
        limits = []
        for k, col in enumerate(i):
            peak = float(np.max(np.abs(b.u_held[:, col])))  # the limit clips each command as the drive received it
            base = b.joint_residual(None, None, col)
            base_sse = float(np.sum(base * base))

            def sse(L, k=k, col=col):
                pp = {"limit_nm": np.full(len(i), 1000.0)}
                pp["limit_nm"][k] = max(L, 0.011)
                r = b.joint_residual(self, pp, col)
                return float(np.sum(r * r))

            fracs = np.linspace(0.3, 1.0, 15)
            vals = [sse(f * peak) for f in fracs]
            j = int(np.argmin(vals))
            if vals[j] >= base_sse:
                limits.append(min(max(1.01 * peak, 0.02), 999.0))  # never active: no evidence
                continue
            lo_f, hi_f = fracs[max(j - 1, 0)], fracs[min(j + 1, len(fracs) - 1)]
            res = minimize_scalar(sse, bounds=(lo_f * peak, hi_f * peak), method="bounded",
                                  options={"xatol": 1e-4 * peak})
            limits.append(float(res.x) if res.fun <= vals[j] else fracs[j] * peak)
        return {"limit_nm": np.array(limits)}


@register_effect
class TorqueBias(Effect):
    name = "torque_bias"
    kind = "actuator"
    needs_command = False
    """Seen on measured torque too: there it is a torque sensor's (or torque constant's) bias/gain error."""
    linear = True
    description = ("A constant torque the drive adds on the joint (current-sensor offset, amplifier bias): "
                   "tau_applied = tau_cmd + b per joint.")
    signature = ("Residual a constant b on the joint: independent of position, velocity and command, present at "
                 "rest (the PID's integrator holds it); on a gravity-free joint the only constant residual.")
    params = (Param("bias_nm", "N m", -50.0, 50.0, 0.0, "constant drive torque b", truth=(0.05, 0.15),
                    scale="torque"),)

    def passive_torque(self, q, qd, ctx, p):
        out = np.zeros(np.shape(q))
        out[..., self.idx(ctx)] = p["bias_nm"]
        return out


@register_effect
class TorqueGain(Effect):
    name = "torque_gain"
    kind = "actuator"
    needs_command = False
    """Seen on measured torque too: there it is a torque sensor's (or torque constant's) bias/gain error."""
    linear = True
    description = ("Torque-constant (gain) error of the drive: tau_applied = k tau_cmd per joint (motor torque "
                   "constant, gear ratio or current-loop scaling off by k).")
    signature = ("Residual ~ (k - 1) tau_cmd: proportional to the command on that joint, in phase with it at every "
                 "frequency, largest at the largest commands (unlike a lag: no phase shift; unlike saturation: "
                 "also at small commands).")
    params = (Param("gain", "-", 0.2, 5.0, 1.0, "applied over commanded torque k", truth=(0.7, 0.85),
                    null=1.0),)

    def actuator_step(self, state, u, ctx, p):
        i = self.idx(ctx)
        out = u.copy()
        out[i] = p["gain"] * u[i]
        return out

    def id_model_scale(self, b, p):
        # in the residual the model's torque is taken back to the command, u = tau_model / k, rather than the command
        # forward to the joint (k u): the logged command is the noisy signal, so a k fitted on k S(u) - tau_model would
        # shrink with the noise (regression dilution), and the score would be in units that k itself scales
        out = np.ones(b.ctx.n_joints)
        out[self.idx(b.ctx)] = 1.0 / np.asarray(p["gain"], float)
        return out


# =====================================================================================
# Sensors
# =====================================================================================
@register_effect
class SensorOffset(Effect):
    name = "sensor_offset"
    kind = "sensor"
    description = ("Constant encoder offset (zero-position calibration error): q_measured = q_true + o. "
                   "Unobservable on a joint whose angle does not change the dynamics (e.g. a vertical yaw axis).")
    signature = ("Residual ~ -dG/dq o: a gravity-torque error that follows the joint angles (position dependent, "
                 "present at rest), on the joints whose gravity load depends on the offset joint.")
    params = (Param("offset_rad", "rad", -0.5, 0.5, 0.0, "encoder offset o", truth=(0.02, 0.05)),)

    def sense(self, q_true, ctx, p):
        out = np.array(q_true, dtype=float)
        out[self.idx(ctx)] += p["offset_rad"]
        return out

    def id_shift(self, b, p):
        out = np.zeros_like(b.q)
        out[:, self.idx(b.ctx)] = p["offset_rad"]
        return out


# =====================================================================================
# Transmissions (motor-side encoder): backlash and joint elasticity
# =====================================================================================
ROTOR_MAX_SUBSTEPS = 16
"""The most physics steps per data sample a simulation spends on a transmission's resonance."""
ROTOR_OMEGA_H = 0.5
"""A transmission resonance omega [rad/s] is resolved when omega h <= 0.5 (h the physics step; the semi-implicit
Euler step is stable up to 2)."""
BACKLASH_CONTACT_SUBSTEPS = 8
"""Backlash contact: as stiff as 8 physics steps per sample resolve (solref time constant 2.5 h, h = dt / 8)."""
RIGID_GAP_RAD = 1e-6
"""A backlash gap below 1e-6 rad (finer than any encoder) is a rigid transmission."""
ROTOR_MAX_ADDED_FRAC = 0.01
"""A rotor may be made heavier for the step by at most 1 % of the link's inertia (that much inertia is added to the
motion below the resonance); a transmission that would need more is simulated rigid."""


def _resolved_rotor(ctx, joint: str, rotor_inertia: float, stiffness: float) -> float | None:
    """The rotor inertia [kg m^2] a simulation at ``ctx.dt`` can resolve behind a spring of ``stiffness`` [N m/rad],
    or ``None`` when the transmission is rigid at that rate (its rotor is then plain armature).

    The coupled resonance is ``omega^2 = k (1/J_r + 1/J_link)``. A fitted rotor lighter than the step resolves
    (often 0: a massless rotor) is raised to the lightest one with ``omega h <= ROTOR_OMEGA_H`` at
    ``ROTOR_MAX_SUBSTEPS`` steps per sample, when that adds at most ``ROTOR_MAX_ADDED_FRAC`` (1 %) of the link's
    inertia: the resonance then lies above the data's band and the motion below it gains at most that inertia. A
    spring stiffer than that is simulated rigid (no spring, the fitted rotor as armature): its deflection is not
    simulated, only the rotor's inertia."""
    jl = max(float(ctx.inertia_diag[joint]), 1e-12)
    if not (math.isfinite(stiffness) and stiffness > 0):
        return None
    omega_max = ROTOR_OMEGA_H * ROTOR_MAX_SUBSTEPS / float(ctx.dt)
    room = omega_max ** 2 / stiffness - 1.0 / jl
    if room <= 0:
        return None
    jr_min = 1.0 / room
    if jr_min > rotor_inertia + ROTOR_MAX_ADDED_FRAC * jl:
        return None
    jr = max(rotor_inertia, jr_min, 1e-6)
    ctx.rotor_omega[joint] = math.sqrt(stiffness * (1.0 / jr + 1.0 / jl))
    return jr


def resolving_step_s(ctx) -> float:
    """The largest physics step [s] that resolves every transmission resonance built into ``ctx``
    (``omega h <= ROTOR_OMEGA_H``); ``inf`` without one."""
    return ROTOR_OMEGA_H / max(ctx.rotor_omega.values()) if ctx.rotor_omega else math.inf


def _add_armature(spec, joint: str, inertia: float) -> None:
    """A rigid transmission's rotor: its inertia adds to the joint's armature."""
    if inertia > 0:
        spec.joint(joint).armature = float(spec.joint(joint).armature + inertia)


def _add_rotor(spec, ctx, joint: str, rotor_inertia: float, tag: str):
    """A rotor on the same axis as ``joint``, driven by the joint's actuator, measured by its encoder.

    Returns the tendon (length = rotor angle - link angle) that couples rotor and link.
    """
    j = spec.joint(joint)
    link = j.parent
    parent = link.parent
    rb = parent.add_body(name=f"{tag}_rotor_{joint}", pos=list(link.pos), quat=list(link.quat))
    # the rotor body's own mass (1e-4 kg) comes from a collision-free geom: MjSpec.to_xml drops an added body's
    # explicit mass, and the written file would not compile (the rotor's inertia is its joint's armature)
    rb.add_geom(name=f"{tag}_rotor_mass_{joint}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.005, 0, 0], mass=1e-4,
                contype=0, conaffinity=0, group=5)
    rname = f"{tag}_rotor_{joint}"
    rb.add_joint(name=rname, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(j.axis), pos=list(j.pos),
                 armature=float(max(rotor_inertia, 1e-6)))
    t = spec.add_tendon(name=f"{tag}_transmission_{joint}")
    t.wrap_joint(rname, 1.0)
    t.wrap_joint(joint, -1.0)
    t.springlength = [0.0, 0.0]
    for a in spec.actuators:
        if a.target == joint:
            a.target = rname
    ctx.rotor_of[joint] = rname
    return t


def _transmitted_torque(b, rotor_inertia, i):
    """Torque through the transmission ~ applied command minus the rotor's own inertia torque."""
    return b.u_applied[:, i] - rotor_inertia * b.qdd[:, i]


@register_effect
class JointElasticity(Effect):
    name = "elasticity"
    kind = "transmission"
    description = ("Elastic transmission (harmonic drive, belt) between a rotor of inertia J_r and the link: "
                   "tau = (theta_rotor - q_link) / c, with light damping (ratio 0.1). The encoder is on the rotor "
                   "(motor side), so the link lags the measurement by c tau.")
    signature = ("Residual ~ dID/dq c tau: a position error proportional to the transmitted torque (load "
                 "dependent), plus the rotor's inertia torque J_r qdd; closed-loop replay shows a "
                 "load-dependent position error.")
    params = (
        Param("compliance_rad_per_nm", "rad/(N m)", 0.0, 1.0, 0.0, "transmission compliance c = 1/stiffness",
              truth=(0.012, 0.02), scale="compliance"),
        Param("rotor_inertia_kgm2", "kg m^2", 0.0, 10.0, 0.0, "rotor (motor-side) inertia J_r",
              truth=(0.3, 0.5), scale="inertia", null=None),
    )
    damping_ratio = 0.1

    def edit_spec(self, spec, ctx, p):
        for j, c, jr in zip(self.joints, p["compliance_rad_per_nm"], p["rotor_inertia_kgm2"]):
            jr_sim = _resolved_rotor(ctx, j, jr, 1.0 / c) if c > 1e-300 else None
            if jr_sim is None:  # no compliance, or too stiff to show at this rate: the rotor is armature
                _add_armature(spec, j, jr)
                continue
            jr = jr_sim
            t = _add_rotor(spec, ctx, j, jr, "elastic")
            k = 1.0 / c
            t.stiffness = [k, 0.0, 0.0] if np.ndim(t.stiffness) else k
            jl = ctx.inertia_diag[j]
            jeff = jr * jl / (jr + jl)
            t.damping = [2 * self.damping_ratio * math.sqrt(k * jeff)] + [0.0] * (len(t.damping) - 1) \
                if np.ndim(t.damping) else 2 * self.damping_ratio * math.sqrt(k * jeff)

    def id_torque(self, b, p):
        i = self.idx(b.ctx)
        return self.on_own_joints(b.ctx, p["rotor_inertia_kgm2"] * b.qdd[:, i], b.qd)

    def id_shift(self, b, p):
        i = self.idx(b.ctx)
        out = np.zeros_like(b.q)
        out[:, i] = p["compliance_rad_per_nm"] * _transmitted_torque(b, p["rotor_inertia_kgm2"], i)
        return out


@register_effect
class Backlash(Effect):
    name = "backlash"
    kind = "transmission"
    description = ("Gear backlash: a dead band of +-b between a rotor of inertia J_r and the link; the link is "
                   "driven only when the gap is closed (stiff contact). The encoder is on the rotor (motor side), "
                   "so the link lags the measurement by b sign(transmitted torque).")
    signature = ("Residual ~ dID/dq b sign(tau): a gravity-torque error of fixed size that flips with the sign of "
                 "the transmitted torque (torque reversals), plus impact spikes when the gap closes (not modelled in "
                 "the residual; visible in closed-loop replay). Detectable on gravity-loaded joints.")
    params = (
        Param("half_gap_rad", "rad", 0.0, 0.2, 0.0, "half backlash b", truth=(0.01, 0.02)),
        Param("rotor_inertia_kgm2", "kg m^2", 0.0, 10.0, 0.0, "rotor (motor-side) inertia J_r",
              truth=(0.1, 0.2), scale="inertia", null=None),
    )
    torque_scale_frac = 0.05
    """The sign of the transmitted torque is smoothed over 5 % of its RMS in the residual."""
    shift_dynamic = False
    """The residual uses the static part of the shift only (gravity-load position error): the
    impacts while the gap closes depend on timing the residual cannot predict reliably."""

    def edit_spec(self, spec, ctx, p):
        for j, gap, jr in zip(self.joints, p["half_gap_rad"], p["rotor_inertia_kgm2"]):
            if gap <= RIGID_GAP_RAD:
                _add_armature(spec, j, jr)
                continue
            # the contact when the gap closes: a MuJoCo limit with time constant 2.5 h at h = dt / 8; its stiffness
            # J_eff / tc^2 scales with the rotor, which is kept at >= 1 % of the link's inertia (ROTOR_MAX_ADDED_FRAC)
            jl = float(ctx.inertia_diag[j])
            jr = max(jr, ROTOR_MAX_ADDED_FRAC * jl, 1e-6)
            tc = 2.5 * float(ctx.dt) / BACKLASH_CONTACT_SUBSTEPS
            ctx.rotor_omega[j] = ROTOR_OMEGA_H * BACKLASH_CONTACT_SUBSTEPS / float(ctx.dt)  # -> exactly 8 substeps
            t = _add_rotor(spec, ctx, j, jr, "backlash")
            t.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            t.range = [-float(gap), float(gap)]
            t.solref_limit = [tc, 1.0]

    def id_torque(self, b, p):
        i = self.idx(b.ctx)
        return self.on_own_joints(b.ctx, p["rotor_inertia_kgm2"] * b.qdd[:, i], b.qd)

    def id_shift(self, b, p):
        i = self.idx(b.ctx)
        tt = _transmitted_torque(b, p["rotor_inertia_kgm2"], i)
        scale = self.torque_scale_frac * np.sqrt(np.mean(b.u_raw[:, i] ** 2, axis=0)) + 1e-9
        out = np.zeros_like(b.q)
        out[:, i] = p["half_gap_rad"] * np.tanh(tt / scale)
        return out
