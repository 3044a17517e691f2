"""Train Stable-Baselines3 agents on Huminitive-PickPlace-v0 (rl-baselines3-zoo style).

Hyperparameters come from ``train/hyperparams/<algo>.yml``, keyed by environment id, in the
rl-baselines3-zoo format (``n_envs``, ``n_timesteps``, ``policy``, ``normalize``,
``policy_kwargs``, ``env_wrapper``, ``env_kwargs`` and the algorithm's own keywords), so the
same file also drives ``python -m rl_zoo3.train --gym-packages huminitive_env -conf ...``.

Each run gets its own folder ``<log-folder>/<algo>/<env id>_<n>/`` holding

* ``config.yml`` (hyperparameters after command-line overrides, arguments, versions) and
  ``command.txt`` (the command line);
* ``best_model.zip`` + ``best_vecnormalize.pkl`` (best periodic evaluation),
  ``last_model.zip`` + ``vecnormalize.pkl`` (end of training, also on Ctrl-C);
* ``checkpoints/`` (model + VecNormalize every ``--save-freq`` steps; ``--resume`` takes one);
* TensorBoard event files, ``progress.csv``, ``eval_metrics.csv`` (success rate, cycle time,
  damage of every evaluation) and ``monitor/`` (per-episode training statistics).

Examples::

    python train/train.py --algo ppo --env Huminitive-PickPlace-v0 --n-timesteps 256 --log-folder /tmp/smoke
    nohup python train/train.py --algo ppo --env Huminitive-PickPlace-v0 --no-progress-bar > train.log 2>&1 &
    python train/train.py --algo ppo --env Huminitive-PickPlace-v0 --resume logs/ppo/Huminitive-PickPlace-v0_1/checkpoints/rl_model_100000_steps.zip
"""

from __future__ import annotations

import argparse
import csv
import importlib
import multiprocessing
import os
import re
import shlex
import shutil
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_HYPERPARAMS = Path(__file__).resolve().parent / "hyperparams"
MONITOR_KEYWORDS = ("is_success", "cycle_time", "object_broken", "object_bruised")

SMOKE_MIN_STEPS = 16
"""Smallest rollout (per env) a tiny run is shrunk to."""
SMOKE_EVAL_EPISODES = 2
"""Evaluation episodes of a run shorter than one rollout (a smoke run)."""


# ----------------------------------------------------------------------------- config handling
def algo_class(algo: str):
    import stable_baselines3 as sb3

    table = {"ppo": sb3.PPO, "a2c": sb3.A2C, "sac": sb3.SAC, "td3": sb3.TD3, "ddpg": sb3.DDPG}
    if algo in ("tqc", "qrdqn"):
        try:
            import sb3_contrib
        except ImportError:
            raise SystemExit(f"--algo {algo} needs sb3-contrib: pip install 'huminitive-env[train]'") from None
        return {"tqc": sb3_contrib.TQC, "qrdqn": sb3_contrib.QRDQN}[algo]
    if algo not in table:
        raise SystemExit(f"unknown --algo {algo!r}; known: {', '.join(table)}, tqc, qrdqn")
    return table[algo]


def read_hyperparams(path: Path, env_id: str) -> dict:
    with open(path) as f:
        data = yaml.safe_load(f) or {}
    if env_id not in data:
        raise SystemExit(f"no hyperparameters for {env_id!r} in {path} (keys: {', '.join(map(str, data))})")
    return dict(data[env_id])


def parse_overrides(items: list[str]) -> dict:
    """``key:value`` pairs (value parsed as YAML), rl-zoo's ``-params`` syntax."""
    out = {}
    for item in items or []:
        key, sep, value = item.partition(":")
        if not sep or not key:
            raise SystemExit(f"--params expects key:value, got {item!r}")
        v = yaml.safe_load(value)
        if isinstance(v, str):  # YAML 1.1 reads "1e-4" as a string
            try:
                v = float(v)
            except ValueError:
                pass
        out[key] = v
    return out


def _eval_python(text: str) -> Any:
    """rl-zoo writes policy_kwargs and normalize as Python expressions; evaluate with torch.nn in scope."""
    import torch as th
    from torch import nn

    return eval(text, {"__builtins__": {}}, {"dict": dict, "nn": nn, "th": th, "True": True, "False": False})


def schedule(value):
    """``lin_<x>``: linear decay from x to 0 (rl-zoo); numbers pass through."""
    if isinstance(value, str) and value.startswith("lin_"):
        initial = float(value[4:])

        def lin(progress_remaining: float) -> float:
            return progress_remaining * initial

        return lin
    return float(value) if isinstance(value, str) else value


def wrapper_chain(spec, training: bool = True) -> Callable | None:
    """rl-zoo's ``env_wrapper`` (name, {name: kwargs}, or a list) as one callable.

    ``training=False`` (the evaluation env) leaves out wrappers that mark themselves
    ``training_only`` (exploration aids such as :class:`huminitive_env.rl.BaselineStartReset`):
    the policy is evaluated from the env's own reset, acting alone.
    """
    from huminitive_env.rl.policy import parse_wrappers

    pairs = [(cls, kw) for cls, kw in parse_wrappers(spec) if training or not getattr(cls, "training_only", False)]
    if not pairs:
        return None

    def wrap(env):
        for cls, kwargs in pairs:
            env = cls(env, **kwargs)
        return env

    return wrap


def split_hyperparams(hp: dict, algo: str) -> dict:
    """The run's parts: model keywords, normalisation, env factory keywords."""
    hp = dict(hp)
    out = {
        "n_envs": int(hp.pop("n_envs", 1)),
        "n_timesteps": int(float(hp.pop("n_timesteps"))),
        "env_kwargs": dict(hp.pop("env_kwargs", None) or {}),
        "env_wrapper": hp.pop("env_wrapper", None),
        "normalize": hp.pop("normalize", False),
    }
    out["callback"] = hp.pop("callback", None)
    for key in ("frame_stack", "vec_env_wrapper", "monitor_kwargs"):
        if hp.get(key) is not None:
            raise SystemExit(f"hyperparameter {key!r} is not supported by train/train.py (use rl_zoo3 for it)")
        hp.pop(key, None)
    norm = out["normalize"]
    if isinstance(norm, str):
        norm = _eval_python(norm)
    if norm is True:
        norm = {}
    if isinstance(norm, dict):
        norm = dict(norm)
        if "gamma" in hp:
            norm.setdefault("gamma", hp["gamma"])
    out["normalize"] = norm if norm is not False else None
    for key in ("policy_kwargs", "replay_buffer_kwargs"):
        if isinstance(hp.get(key), str):
            hp[key] = _eval_python(hp[key])
    if isinstance(hp.get("replay_buffer_class"), str):  # rl-zoo names it: HerReplayBuffer
        name = hp["replay_buffer_class"]
        import stable_baselines3 as sb3
        from stable_baselines3.common.buffers import ReplayBuffer

        cls = getattr(sb3, name, None)
        if not (isinstance(cls, type) and issubclass(cls, ReplayBuffer)):
            raise SystemExit(f"replay_buffer_class {name!r} is not a stable_baselines3 replay buffer")
        hp["replay_buffer_class"] = cls
    for key in ("learning_rate", "clip_range", "clip_range_vf"):
        if key in hp:
            hp[key] = schedule(hp[key])
    if "train_freq" in hp and isinstance(hp["train_freq"], list):
        hp["train_freq"] = tuple(hp["train_freq"])
    out["model_kwargs"] = hp
    return out


def shrink_for_smoke(parts: dict, algo: str) -> list[str]:
    """A run shorter than one rollout still completes a rollout, an update and an evaluation; notes of the changes."""
    notes = []
    kw, n_envs, total = parts["model_kwargs"], parts["n_envs"], parts["n_timesteps"]
    if algo in ("ppo", "a2c"):
        n_steps = int(kw.get("n_steps", 2048 if algo == "ppo" else 5))
        if n_steps * n_envs > total:
            new = max(SMOKE_MIN_STEPS, total // n_envs)
            kw["n_steps"] = new
            notes.append(f"n_steps {n_steps} -> {new} (run shorter than one rollout)")
        if algo == "ppo":
            rollout = kw["n_steps"] * n_envs if "n_steps" in kw else 2048 * n_envs
            bs = int(kw.get("batch_size", 64))
            if bs > rollout:
                kw["batch_size"] = rollout
                notes.append(f"batch_size {bs} -> {rollout}")
    else:
        ls = int(kw.get("learning_starts", 100))
        if ls >= total:
            kw["learning_starts"] = max(1, total // 2)
            notes.append(f"learning_starts {ls} -> {kw['learning_starts']}")
    return notes


def stretch_her_start(parts: dict, episode_steps: int | None) -> list[str]:
    """HER samples goals from finished episodes: an off-policy HER run's ``learning_starts`` is raised until every
    env has finished one (``episode_steps``: the env's time limit). Notes of the change; a run too short is refused.
    Call it after :func:`shrink_for_smoke` (which may lower ``learning_starts``)."""
    kw, n_envs, total = parts["model_kwargs"], parts["n_envs"], parts["n_timesteps"]
    if not (episode_steps and _is_her(kw.get("replay_buffer_class"))):
        return []
    need = episode_steps * n_envs + n_envs
    if total <= need:
        raise SystemExit(f"a HER run needs more than max_episode_steps x n_envs = {episode_steps} x {n_envs} "
                         f"steps (one finished episode per env before learning); got n_timesteps {total}")
    ls = int(kw.get("learning_starts", 100))
    if ls >= need:
        return []
    kw["learning_starts"] = need
    return [f"learning_starts {ls} -> {need} (HER: one finished episode per env)"]


def _is_her(cls) -> bool:
    return cls is not None and getattr(cls, "__name__", str(cls)) == "HerReplayBuffer"


# ----------------------------------------------------------------------------- environments
def make_env_fn(env_id: str, rank: int, env_kwargs: dict, wrap_spec, monitor_file: str | None,
                gym_packages: tuple[str, ...], training: bool = True):
    def _init():
        import gymnasium as gym
        from stable_baselines3.common.monitor import Monitor

        import huminitive_env  # noqa: F401  (registers the env in the worker)

        for pkg in gym_packages:
            importlib.import_module(pkg)
        env = gym.make(env_id, **env_kwargs)
        wrap = wrapper_chain(wrap_spec, training)
        if wrap is not None:
            env = wrap(env)
        # Monitor outermost: episode returns are those of the reward the agent is trained on.
        return Monitor(env, monitor_file, info_keywords=MONITOR_KEYWORDS)

    return _init


def build_vec_env(env_id, n, parts, seed, monitor_dir, vec_env: str, gym_packages, start_method: str | None = None,
                  training: bool = True):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns = [make_env_fn(env_id, i, parts["env_kwargs"], parts["env_wrapper"],
                       str(monitor_dir / str(i)) if monitor_dir else None, gym_packages, training) for i in range(n)]
    if vec_env == "subproc" and n > 1:
        # fork: workers start in milliseconds (no re-import of torch); they never run torch ops.
        venv = SubprocVecEnv(fns, start_method=start_method)
    else:
        venv = DummyVecEnv(fns)
    venv.seed(seed)
    return venv


def baseline_start_steps(venv, before: int = 0) -> int:
    """Env steps the exploration aid's baseline took in resets, summed over the training envs (0 without it),
    plus ``before`` (those of the run a resumed run continues)."""
    if not venv.has_attr("baseline_env_steps"):  # asks the workers; get_attr would kill a SubprocVecEnv worker
        return before
    return before + int(sum(venv.get_attr("baseline_env_steps")))


# ----------------------------------------------------------------------------- callbacks
def callbacks_module():
    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

    class SaveVecNormalize(BaseCallback):
        """On a new best evaluation: the training env's statistics beside best_model.zip."""

        def __init__(self, path: Path):
            super().__init__()
            self.path = path

        def _on_step(self) -> bool:
            vn = self.model.get_vec_normalize_env()
            if vn is not None:
                vn.save(str(self.path))
            return True

    class TaskEvalCallback(EvalCallback):
        """EvalCallback (env's is_success) + cycle time and damage, in TensorBoard and a CSV; also
        evaluates once at the end of training if the last periodic evaluation is older."""

        def __init__(self, *args, metrics_csv: Path, best_by: str = "task", baseline_steps_before: int = 0, **kwargs):
            if best_by not in ("task", "reward"):
                raise ValueError(f"best_by must be 'task' or 'reward', got {best_by!r}")
            self.best_by = best_by
            if best_by == "task":  # this class saves the best model itself (see _record)
                self._best_path = kwargs.pop("best_model_save_path", None)
                self._on_new_best = kwargs.pop("callback_on_new_best", None)
            super().__init__(*args, **kwargs)
            self.baseline_steps_before = int(baseline_steps_before)
            self.metrics_csv = metrics_csv
            self._rows: list[dict] = []
            self._last_eval_step = -1
            self.best_task_score: tuple = (-np.inf,)

        def _init_callback(self) -> None:
            super()._init_callback()
            if self.best_by == "task" and self._on_new_best is not None:
                self._on_new_best.init_callback(self.model)

        def _log_success_callback(self, locals_, globals_):
            super()._log_success_callback(locals_, globals_)
            if locals_["done"]:
                info = locals_["info"]
                self._rows.append({k: info.get(k) for k in MONITOR_KEYWORDS})

        def _on_step(self) -> bool:
            due = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
            if due:
                self._rows = []
            ok = super()._on_step()
            if due:
                self._record()
            return ok

        def _record(self) -> None:
            self._last_eval_step = self.num_timesteps
            rows = self._rows
            if not rows:
                return
            succ = [r for r in rows if r["is_success"]]
            ct = float(np.mean([r["cycle_time"] for r in succ])) if succ else float("nan")
            aid = baseline_start_steps(self.training_env, self.baseline_steps_before)
            row = {
                "timesteps": self.num_timesteps,
                "episodes": len(rows),
                "mean_reward": self.last_mean_reward,
                "success_rate": len(succ) / len(rows),
                "cycle_time_s": ct,
                "damage_rate": sum(bool(r["object_broken"] or r["object_bruised"]) for r in rows) / len(rows),
                # agent steps + the exploration aid's baseline steps in resets: the honest env-step count
                "baseline_start_steps": aid,
                "env_steps": self.num_timesteps + aid,
            }
            if self.best_by == "task":
                # success first, then no damage, then the shortest cycle (the comparison's metrics);
                # the mean training reward includes shaping terms that do not rank policies.
                score = (row["success_rate"], -row["damage_rate"], -ct if succ else -np.inf)
                if score > self.best_task_score:
                    self.best_task_score = score
                    if self._best_path is not None:
                        self.model.save(os.path.join(self._best_path, "best_model"))
                    if self._on_new_best is not None:
                        self._on_new_best.on_step()
                    if self.verbose:
                        print(f"new best model (success {row['success_rate']:.0%}, cycle time {ct:.2f} s)", flush=True)
            self.logger.record("eval/cycle_time_s", ct)
            self.logger.record("eval/damage_rate", row["damage_rate"])
            new = not self.metrics_csv.exists()
            with open(self.metrics_csv, "a", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(row))
                if new:
                    w.writeheader()
                w.writerow(row)
            if self.verbose:
                print(f"eval @ {self.num_timesteps}: success {row['success_rate']:.0%}, cycle time {ct:.2f} s, "
                      f"damage {row['damage_rate']:.0%}, mean reward {row['mean_reward']:.2f}", flush=True)

        def _on_training_end(self) -> None:
            if self.eval_freq > 0 and self._last_eval_step != self.num_timesteps:
                saved, self.n_calls = self.n_calls, self.eval_freq
                try:
                    self._on_step()
                finally:
                    self.n_calls = saved

    class EpisodeStats(BaseCallback):
        """rollout/cycle_time_s (successful episodes) and rollout/damage_rate from the Monitor."""

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            buf = list(self.model.ep_info_buffer or [])
            if not buf or "cycle_time" not in buf[0]:
                return
            succ = [e["cycle_time"] for e in buf if e.get("is_success")]
            if succ:
                self.logger.record("rollout/cycle_time_s", float(np.mean(succ)))
            self.logger.record("rollout/damage_rate",
                               float(np.mean([bool(e.get("object_broken") or e.get("object_bruised")) for e in buf])))

    class WallTimeBudget(BaseCallback):
        """Stop training (cleanly: final evaluation and saves still run) after ``budget_s`` seconds."""

        def __init__(self, budget_s: float):
            super().__init__()
            self.budget_s = float(budget_s)
            self.stopped = False

        def _on_training_start(self) -> None:
            self._t0 = time.time()

        def _on_step(self) -> bool:
            if time.time() - self._t0 > self.budget_s:
                self.stopped = True
                print(f"wall-time budget of {self.budget_s:.0f} s reached at {self.num_timesteps} steps", flush=True)
                return False
            return True

    return SaveVecNormalize, TaskEvalCallback, EpisodeStats, WallTimeBudget


# ----------------------------------------------------------------------------- run folders
def next_run_dir(log_folder: Path, algo: str, env_id: str, name: str | None) -> Path:
    base = log_folder / algo
    base.mkdir(parents=True, exist_ok=True)
    if name:
        run = base / name
        if run.exists() and any(p.suffix != ".log" for p in run.iterdir()):  # a nohup log may be there already
            raise SystemExit(f"run folder {run} exists and is not empty")
        run.mkdir(parents=True, exist_ok=True)
        return run
    ids = [int(m.group(1)) for p in base.iterdir() if (m := re.fullmatch(re.escape(env_id) + r"_(\d+)", p.name))]
    run = base / f"{env_id}_{max(ids, default=0) + 1}"
    run.mkdir()
    return run


def resolve_resume(path: Path) -> tuple[Path, Path | None, Path | None]:
    """(model zip, its VecNormalize file or None, the run's config.yml or None) of --resume PATH."""
    path = Path(path)
    if path.is_dir():  # a run folder: its newest checkpoint, else its last model
        cks = sorted((path / "checkpoints").glob("rl_model_*_steps.zip"),
                     key=lambda p: int(re.search(r"_(\d+)_steps", p.name).group(1)))
        path = cks[-1] if cks else path / "last_model.zip"
    if not path.is_file():
        raise SystemExit(f"--resume: no model file {path}")
    m = re.fullmatch(r"(.*)_(\d+)_steps\.zip", path.name)
    if m:
        vn = path.with_name(f"{m.group(1)}_vecnormalize_{m.group(2)}_steps.pkl")
    elif path.name == "best_model.zip":
        vn = path.with_name("best_vecnormalize.pkl")
    else:
        vn = path.with_name("vecnormalize.pkl")
    cfg = next((d / "config.yml" for d in (path.parent, path.parent.parent) if (d / "config.yml").is_file()), None)
    return path, (vn if vn.is_file() else None), cfg


def versions() -> dict:
    import gymnasium
    import mujoco
    import stable_baselines3
    import torch

    v = {"python": sys.version.split()[0], "stable_baselines3": stable_baselines3.__version__,
         "torch": torch.__version__, "gymnasium": gymnasium.__version__, "mujoco": mujoco.__version__,
         "numpy": np.__version__}
    return {k: str(x) for k, x in v.items()}


# ----------------------------------------------------------------------------- main
def ensure_importable() -> None:
    """Run from a checkout without installing: put the repository on the path (workers too)."""
    try:
        import huminitive_env  # noqa: F401
    except ImportError:
        sys.path.insert(0, str(ROOT))
        os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--algo", default="ppo", help="ppo (shipped config), sac, a2c, td3, ddpg")
    p.add_argument("--env", default="Huminitive-PickPlace-v0", help="environment id (default %(default)s)")
    p.add_argument("-conf", "--hyperparams-file", type=Path, default=None,
                   help="YAML keyed by env id (default train/hyperparams/<algo>.yml)")
    p.add_argument("-params", "--params", nargs="*", default=[], metavar="KEY:VALUE",
                   help="override hyperparameters, e.g. n_envs:1 learning_rate:1e-4")
    p.add_argument("-n", "--n-timesteps", type=int, default=-1, help="total timesteps (default: from the YAML)")
    p.add_argument("-f", "--log-folder", type=Path, default=Path("logs"), help="root of the run folders")
    p.add_argument("--run-name", default=None, help="run folder name (default <env id>_<next number>)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resume", type=Path, default=None,
                   help="continue from a checkpoint zip (or a run folder: its newest checkpoint); trains until "
                        "the model's step count reaches --n-timesteps, into a new run folder")
    p.add_argument("--time-budget-s", type=float, default=0.0,
                   help="stop after this many seconds of training (0: no limit); the run is saved as usual")
    p.add_argument("--eval-freq", type=int, default=25_000, help="evaluate every N steps (0: never)")
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--best-by", choices=("task", "reward"), default="task",
                   help="best_model.zip: highest success rate, then least damage, then shortest cycle time "
                        "('task', default) or highest mean training reward (SB3's EvalCallback, 'reward')")
    p.add_argument("--save-freq", type=int, default=100_000, help="checkpoint every N steps (0: never)")
    p.add_argument("--vec-env", choices=("subproc", "dummy"), default="subproc")
    p.add_argument("--start-method", choices=("fork", "forkserver", "spawn"), default=None,
                   help="SubprocVecEnv start method (default fork where available, else SB3's default)")
    p.add_argument("--gym-packages", nargs="*", default=[], help="extra modules to import (env registration)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--torch-threads", type=int, default=1, help="torch threads of the learner (default 1)")
    p.add_argument("--no-progress-bar", action="store_true", help="no tqdm/rich progress bar (background runs)")
    p.add_argument("-v", "--verbose", type=int, default=1)
    return p


def main(argv: list[str] | None = None) -> Path:
    args = build_parser().parse_args(argv)
    ensure_importable()
    import gymnasium as gym
    import torch
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize

    import huminitive_env  # noqa: F401
    from huminitive_env.atomic import write_text_atomic

    for pkg in args.gym_packages:
        importlib.import_module(pkg)
    gym.spec(args.env)  # fails early on an unknown id
    torch.set_num_threads(max(1, args.torch_threads))
    algo = args.algo.lower()
    cls = algo_class(algo)

    resume_model = resume_vn = resume_cfg = None
    resumed: dict = {}  # the resumed run's config.yml
    if args.resume is not None:
        resume_model, resume_vn, resume_cfg = resolve_resume(args.resume)
        if resume_cfg is not None:
            with open(resume_cfg) as f:
                resumed = yaml.safe_load(f) or {}
    if resume_cfg is not None and args.hyperparams_file is None:
        hp = dict(resumed["hyperparams"])
        hp_source = str(resume_cfg)
    else:
        hp_file = args.hyperparams_file or DEFAULT_HYPERPARAMS / f"{algo}.yml"
        hp = read_hyperparams(hp_file, args.env)
        hp_source = str(hp_file)
    hp.update(parse_overrides(args.params))
    if args.n_timesteps > 0:
        hp["n_timesteps"] = args.n_timesteps
    saved_hp = dict(hp)
    parts = split_hyperparams(hp, algo)
    notes = shrink_for_smoke(parts, algo)
    smoke = bool(notes)
    notes += stretch_her_start(parts, parts["env_kwargs"].get("max_episode_steps", gym.spec(args.env).max_episode_steps))
    n_envs, total = parts["n_envs"], parts["n_timesteps"]
    eval_episodes = args.eval_episodes
    if smoke and eval_episodes > SMOKE_EVAL_EPISODES:
        eval_episodes = SMOKE_EVAL_EPISODES
        notes.append(f"eval episodes {args.eval_episodes} -> {eval_episodes} (smoke run)")

    run = next_run_dir(args.log_folder, algo, args.env, args.run_name)
    command = "python " + " ".join(shlex.quote(a) for a in ([sys.argv[0]] + (argv if argv is not None else sys.argv[1:])))
    write_text_atomic(run / "command.txt", command + "\n")
    config = {
        "env_id": args.env, "algo": algo, "seed": args.seed, "n_timesteps": total,
        "hyperparams_source": hp_source, "hyperparams": saved_hp, "adjustments": notes,
        "resumed_from": str(resume_model) if resume_model else None,
        "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
        "versions": versions(), "command": command,
    }
    write_text_atomic(run / "config.yml", yaml.safe_dump(config, sort_keys=False))
    if args.verbose:
        print(f"run folder: {run}\nhyperparameters: {hp_source}" + "".join(f"\n  note: {n}" for n in notes), flush=True)

    set_random_seed(args.seed)
    gym_packages = tuple(args.gym_packages)
    (run / "monitor").mkdir(exist_ok=True)
    start = args.start_method or ("fork" if "fork" in multiprocessing.get_all_start_methods() else None)
    venv = build_vec_env(args.env, n_envs, parts, args.seed, run / "monitor", args.vec_env, gym_packages, start)
    eval_env = build_vec_env(args.env, 1, parts, args.seed + 10_000, None, "dummy", gym_packages, training=False)
    norm = parts["normalize"]
    if norm is not None:
        if resume_vn is not None:
            venv = VecNormalize.load(str(resume_vn), venv)
            venv.training = True
        else:
            venv = VecNormalize(venv, **norm)
        eval_env = VecNormalize(eval_env, training=False, norm_obs=norm.get("norm_obs", True), norm_reward=False,
                                clip_obs=norm.get("clip_obs", 10.0), gamma=norm.get("gamma", 0.99))

    # a resumed run's env-step count continues from the run it resumes (that run's total: exact when resuming its
    # last checkpoint, an overcount by the steps after the checkpoint otherwise)
    aid_before = int(resumed.get("baseline_start_steps") or 0)
    if resume_model is not None:
        model = cls.load(str(resume_model), env=venv, device=args.device)
        model.set_random_seed(args.seed)
        already = int(model.num_timesteps)
    else:
        model = cls(env=venv, seed=args.seed, device=args.device, verbose=0, **parts["model_kwargs"])
        already = 0
    model.set_logger(configure(str(run), ["stdout", "csv", "tensorboard"] if args.verbose else ["csv", "tensorboard"]))

    SaveVecNormalize, TaskEvalCallback, EpisodeStats, WallTimeBudget = callbacks_module()
    remaining = max(0, total - already)
    from huminitive_env.rl.policy import parse_wrappers  # rl-zoo's callback entries have env_wrapper's form

    cbs = [EpisodeStats()] + [cls(**kwargs) for cls, kwargs in parse_wrappers(parts["callback"])]
    budget = WallTimeBudget(args.time_budget_s) if args.time_budget_s > 0 else None
    if budget is not None:
        cbs.append(budget)
    if args.eval_freq > 0:
        freq = max(1, min(args.eval_freq, max(remaining, 1)) // n_envs)
        cbs.append(TaskEvalCallback(eval_env, n_eval_episodes=eval_episodes, eval_freq=freq,
                                    best_model_save_path=str(run), log_path=str(run), deterministic=True,
                                    callback_on_new_best=SaveVecNormalize(run / "best_vecnormalize.pkl")
                                    if norm is not None else None,
                                    metrics_csv=run / "eval_metrics.csv", best_by=args.best_by,
                                    baseline_steps_before=aid_before,
                                    verbose=args.verbose))
    if args.save_freq > 0:
        cbs.append(CheckpointCallback(save_freq=max(1, min(args.save_freq, max(remaining, 1)) // n_envs),
                                      save_path=str(run / "checkpoints"), name_prefix="rl_model",
                                      save_vecnormalize=norm is not None))

    t0 = time.time()
    interrupted = False
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=CallbackList(cbs), reset_num_timesteps=resume_model is None,
                        progress_bar=not args.no_progress_bar, tb_log_name="tb")
        elif args.verbose:
            print(f"model already has {already} >= {total} timesteps; nothing to train", flush=True)
    except KeyboardInterrupt:
        interrupted = True
        print("interrupted: saving the last model", flush=True)
    finally:
        wall = time.time() - t0
        model.save(str(run / "last_model.zip"))
        vn = model.get_vec_normalize_env()
        if vn is not None:
            vn.save(str(run / "vecnormalize.pkl"))
        if not (run / "best_model.zip").exists():
            shutil.copyfile(run / "last_model.zip", run / "best_model.zip")
            if vn is not None:
                shutil.copyfile(run / "vecnormalize.pkl", run / "best_vecnormalize.pkl")
        config.update(trained_timesteps=int(model.num_timesteps) - already, final_timesteps=int(model.num_timesteps),
                      wall_time_s=round(wall, 1), interrupted=interrupted,
                      stopped_by_time_budget=bool(budget is not None and budget.stopped),
                      steps_per_s=round((int(model.num_timesteps) - already) / max(wall, 1e-9), 1),
                      baseline_start_steps=baseline_start_steps(venv, aid_before))
        write_text_atomic(run / "config.yml", yaml.safe_dump(config, sort_keys=False))
        venv.close()
        eval_env.close()
    if args.verbose:
        print(f"done: {int(model.num_timesteps) - already} steps in {wall:.1f} s -> {run}", flush=True)
    return run


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    main()
