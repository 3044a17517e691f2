"""A trained Stable-Baselines3 model as a policy on the unwrapped environment.

:func:`load_policy` reads a model zip, its VecNormalize statistics and its run's
``config.yml`` (written by ``train/train.py``, or rl-baselines3-zoo's) and returns an
:class:`SB3Policy` whose ``predict(obs)`` takes the *environment's* observation and returns an
*environment* action, like :class:`huminitive_env.baseline.PIDBaselinePolicy`. Training-time
wrappers are replayed: :class:`ResidualBaselineWrapper` runs its :class:`ResidualController`
here (the same code), the reward and physics-randomisation wrappers have no effect on acting
and are skipped. So :func:`huminitive_env.evaluation.run_episodes` evaluates the learned
policy and the baseline on the very same environment and seeds.
"""

from __future__ import annotations

import importlib
import io
import json
import pickle
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from huminitive_env.rl.demo_starts import BaselineStartReset
from huminitive_env.rl.physics import PhysicsRandomization
from huminitive_env.rl.residual import ResidualBaselineWrapper, ResidualController
from huminitive_env.rl.reward import CycleTimeReward

__all__ = ["SB3Policy", "load_policy", "load_config", "find_vecnormalize", "find_config", "policy_files",
           "parse_wrappers"]

ACT_ONLY_WRAPPERS = (CycleTimeReward, PhysicsRandomization, BaselineStartReset)
"""Wrappers that change rewards, physics or where episodes start, but not how the policy maps
observations to actions (evaluation leaves them out)."""
CONTRIB_ALGOS = ("tqc", "qrdqn", "trpo", "ars")
"""sb3-contrib's algorithms, by the lower-case name SB3's zoo uses (the class is its upper case)."""
EVAL_ENV_KEYS = ("control_mode", "frame_skip", "max_joint_delta")
"""Keys of a run's env_kwargs that evaluation must reproduce (the object and physics it sets itself)."""


class _ConfigLoader(yaml.SafeLoader):
    """Safe YAML plus the OrderedDict tag rl-baselines3-zoo writes into its config.yml."""


def _ordered_dict(loader, node):
    pairs = loader.construct_sequence(node.value[0], deep=True) if node.value else []
    return {k: v for k, v in pairs}


_ConfigLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)


def load_config(path: str | Path) -> dict:
    """A run's config: ``train/train.py``'s (``hyperparams`` inside) or rl-zoo's (flat)."""
    with open(path) as f:
        data = yaml.load(f, Loader=_ConfigLoader) or {}
    if "hyperparams" not in data:  # rl-baselines3-zoo: the hyperparameters themselves
        data = {"hyperparams": data}
    return data


def find_vecnormalize(model_path: str | Path) -> Path | None:
    """The statistics saved with ``model_path``: a checkpoint's own, best_vecnormalize.pkl for
    best_model.zip, else vecnormalize.pkl beside it or in an rl-zoo ``<env id>/`` subfolder."""
    p = Path(model_path)
    m = re.fullmatch(r"(.*)_(\d+)_steps\.zip", p.name)  # a CheckpointCallback checkpoint
    if m and (p.parent / f"{m.group(1)}_vecnormalize_{m.group(2)}_steps.pkl").is_file():
        return p.parent / f"{m.group(1)}_vecnormalize_{m.group(2)}_steps.pkl"
    names = (["best_vecnormalize.pkl"] if p.stem == "best_model" else []) + ["vecnormalize.pkl"]
    for folder in (p.parent, *[d for d in sorted(p.parent.glob("*/")) if d.is_dir()]):
        for n in names:
            if (folder / n).is_file():
                return folder / n
    return None


def find_config(model_path: str | Path) -> Path | None:
    """config.yml beside the model, in an rl-zoo ``<env id>/`` subfolder, or one level up (checkpoints/)."""
    p = Path(model_path)
    for folder in (p.parent, *[d for d in sorted(p.parent.glob("*/")) if d.is_dir()], p.parent.parent):
        if (folder / "config.yml").is_file():
            return folder / "config.yml"
    return None


def policy_files(model_path: str | Path, vecnormalize_path: str | Path | None = None,
                 config_path: str | Path | None = None) -> list[Path]:
    """The files :func:`load_policy` reads for these arguments: the model zip, then the VecNormalize
    statistics and the run's config.yml (given, else found beside the model; left out when there are
    none). Their :func:`huminitive_env.jobs.file_digest` keys an evaluation job to the policy's contents."""
    model_path, vn, conf = _policy_paths(model_path, vecnormalize_path, config_path)
    return [model_path] + [p for p in (vn, conf) if p is not None]


def _policy_paths(model_path, vecnormalize_path, config_path) -> tuple[Path, Path | None, Path | None]:
    """(model, VecNormalize statistics or None, config.yml or None): the given ones, else those found beside."""
    model_path = Path(model_path)
    vn = Path(vecnormalize_path) if vecnormalize_path else find_vecnormalize(model_path)
    conf = Path(config_path) if config_path else find_config(model_path)
    return model_path, vn, conf


def _resolve(name):
    if isinstance(name, type):
        return name
    module, _, cls = str(name).rpartition(".")
    return getattr(importlib.import_module(module), cls)


def parse_wrappers(spec) -> list[tuple[type, dict]]:
    """rl-zoo ``env_wrapper`` value (a name, a {name: kwargs} dict, or a list of them) as classes."""
    if spec is None:
        return []
    out = []
    for item in spec if isinstance(spec, list) else [spec]:
        if isinstance(item, dict):
            if len(item) != 1:
                raise ValueError(f"env_wrapper entries are {{name: kwargs}} with one name, got {item!r}")
            (name, kwargs), = item.items()
        else:
            name, kwargs = item, {}
        out.append((_resolve(name), dict(kwargs or {})))
    return out


def _algo_class(model_path: Path, algo: str | None):
    import stable_baselines3 as sb3

    if algo:
        if algo.lower() in CONTRIB_ALGOS:
            return getattr(importlib.import_module("sb3_contrib"), algo.upper())
        return getattr(sb3, algo.upper())
    with zipfile.ZipFile(model_path) as z:
        data = json.loads(z.read("data"))
    module = str(data.get("policy_class", {}).get("__module__", ""))
    for name in CONTRIB_ALGOS:  # rl-zoo configs name no algo
        if module.startswith(f"sb3_contrib.{name}."):
            return getattr(importlib.import_module("sb3_contrib"), name.upper())
    for name in ("sac", "td3", "ddpg", "dqn"):
        if f".{name}." in module:
            return getattr(sb3, name.upper())
    return sb3.PPO


class SB3Policy:
    """``predict(obs) -> (action, None)`` on the environment's observation; one instance per env."""

    def __init__(self, model, obs_rms=None, controller: ResidualController | None = None,
                 env_kwargs: dict | None = None, name: str = "sb3"):
        self.model = model
        self.vecnormalize = obs_rms
        self.controller = controller
        self.env_kwargs = dict(env_kwargs or {})
        self.name = name
        self._obs_shape = tuple(model.observation_space.shape)

    def reset(self) -> None:
        if self.controller is not None:
            self.controller.reset()

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float32)
        batched = obs.ndim == 2
        if batched:
            if obs.shape[0] != 1:
                raise ValueError("SB3Policy drives one environment; use one policy per env")
            if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]):
                self.reset()
            obs = obs[0]
        x = self.controller.observe(obs) if self.controller is not None else obs
        if x.shape != self._obs_shape:
            raise ValueError(f"policy {self.name!r} was trained on observations of shape {self._obs_shape} but gets "
                             f"{x.shape}: the environment changed since training; retrain (train/train.py)")
        if self.vecnormalize is not None:
            x = self.vecnormalize.normalize_obs(x[None]).astype(np.float32)[0]
        a, _ = self.model.predict(x, deterministic=deterministic)
        a = np.asarray(a, dtype=np.float32).reshape(-1)
        if self.controller is not None:
            a = self.controller.combine(a)
        return (a[None, :] if batched else a), state


def load_policy(model_path: str | Path, vecnormalize_path: str | Path | None = None,
                config_path: str | Path | None = None, name: str | None = None,
                device: str = "cpu") -> SB3Policy:
    """Load ``model_path`` (+ statistics and config found beside it unless given)."""
    model_path, vecnormalize_path, config_path = _policy_paths(model_path, vecnormalize_path, config_path)
    if not model_path.is_file():
        raise FileNotFoundError(f"no model file {model_path}")
    config: dict[str, Any] = load_config(config_path) if config_path else {"hyperparams": {}}
    hp = config.get("hyperparams", {})
    obs_rms = None
    if vecnormalize_path is not None:
        with open(vecnormalize_path, "rb") as f:
            obs_rms = pickle.load(f)  # a VecNormalize without its venv: normalize_obs works
        obs_rms.training = False
        if not getattr(obs_rms, "norm_obs", True):
            obs_rms = None
    controller = None
    for cls, kwargs in parse_wrappers(hp.get("env_wrapper")):
        if issubclass(cls, ResidualBaselineWrapper):
            if controller is not None:
                raise ValueError("more than one ResidualBaselineWrapper in the config")
            controller = ResidualController(**kwargs)
        elif not issubclass(cls, ACT_ONLY_WRAPPERS):
            raise ValueError(f"cannot replay training wrapper {cls.__name__} on the unwrapped environment")
    env_kwargs = {k: v for k, v in (hp.get("env_kwargs") or {}).items() if k in EVAL_ENV_KEYS}
    if controller is not None and "max_joint_delta" in env_kwargs:
        controller = ResidualController(controller.scale, max_joint_delta=env_kwargs["max_joint_delta"],
                                        baseline_config=controller.baseline.config)
    algo_cls = _algo_class(model_path, config.get("algo"))
    with open(model_path, "rb") as f:
        model = algo_cls.load(io.BytesIO(f.read()), device=device)
    return SB3Policy(model, obs_rms, controller, env_kwargs, name=name or model_path.parent.name)
