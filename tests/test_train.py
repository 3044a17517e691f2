"""train/train.py: smoke run, saved run folder, resume; the rl-baselines3-zoo registration path.

Run from tests/ with the repository on PYTHONPATH (see the project README); these tests use a
few hundred environment steps each.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

REPO = Path(__file__).resolve().parents[1]
TRAIN = REPO / "train" / "train.py"
PPO_YML = REPO / "train" / "hyperparams" / "ppo.yml"                    # PPO from scratch (the default)
RESIDUAL_YML = REPO / "train" / "hyperparams" / "ppo_residual.yml"      # the shipped residual policy
ENV_ID = "Huminitive-PickPlace-v0"


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    env.setdefault("MUJOCO_GL", "egl")
    return env


def _train_module():
    spec = importlib.util.spec_from_file_location("huminitive_train_script", TRAIN)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory) -> Path:
    """The documented smoke command, verbatim (ppo.yml's 4 SubprocVecEnv workers), into a temp folder."""
    logs = tmp_path_factory.mktemp("logs")
    cmd = [sys.executable, str(TRAIN), "--algo", "ppo", "--env", ENV_ID, "--n-timesteps", "256",
           "--log-folder", str(logs)]
    proc = subprocess.run(cmd, cwd=REPO, env=_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    runs = sorted((logs / "ppo").iterdir())
    assert len(runs) == 1
    return runs[0]


def test_smoke_run_folder_holds_config_models_and_statistics(smoke_run):
    run = smoke_run
    assert run.name == f"{ENV_ID}_1"
    for name in ("config.yml", "command.txt", "vecnormalize.pkl", "best_model.zip", "best_vecnormalize.pkl",
                 "last_model.zip", "eval_metrics.csv", "progress.csv"):
        assert (run / name).is_file(), name
    assert list(run.glob("events.out.tfevents.*")), "no TensorBoard event file"
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == [
        "rl_model_256_steps.zip", "rl_model_vecnormalize_256_steps.pkl"]
    cfg = yaml.safe_load((run / "config.yml").read_text())
    assert cfg["env_id"] == ENV_ID and cfg["algo"] == "ppo" and cfg["n_timesteps"] == 256
    assert cfg["final_timesteps"] >= 256
    assert cfg["hyperparams"]["n_envs"] == 4
    assert cfg["hyperparams"]["env_wrapper"] == yaml.safe_load(PPO_YML.read_text())[ENV_ID]["env_wrapper"]
    # the from-scratch run's exploration aid: the baseline's reset steps are counted, apart from the agent's
    assert cfg["baseline_start_steps"] > 0
    assert "--n-timesteps 256" in (run / "command.txt").read_text()
    with open(run / "eval_metrics.csv") as f:
        header, row = f.read().splitlines()[:2]
    assert header.startswith("timesteps,episodes,mean_reward,success_rate,cycle_time_s")
    assert header.endswith(",baseline_start_steps,env_steps")
    cols = dict(zip(header.split(","), row.split(",")))
    assert int(cols["env_steps"]) == int(cols["timesteps"]) + int(cols["baseline_start_steps"])


def test_resume_from_checkpoint(smoke_run, tmp_path):
    train = _train_module()
    ckpt = smoke_run / "checkpoints" / "rl_model_256_steps.zip"
    run = train.main(["--resume", str(ckpt), "--n-timesteps", "320", "--log-folder", str(tmp_path),
                      "--vec-env", "dummy", "--eval-freq", "0", "--save-freq", "0", "--no-progress-bar", "-v", "0"])
    cfg = yaml.safe_load((run / "config.yml").read_text())
    assert cfg["resumed_from"] == str(ckpt)
    assert cfg["hyperparams"]["env_wrapper"]  # taken over from the resumed run's config.yml
    assert cfg["final_timesteps"] > 256 and cfg["trained_timesteps"] == cfg["final_timesteps"] - 256
    assert (run / "last_model.zip").is_file() and (run / "vecnormalize.pkl").is_file()
    from stable_baselines3 import PPO

    assert PPO.load(run / "last_model.zip", device="cpu").num_timesteps == cfg["final_timesteps"]
    # A run folder as --resume target picks its newest checkpoint.
    assert train.resolve_resume(smoke_run)[0] == ckpt


@pytest.mark.parametrize("path,n_envs", [(PPO_YML, 4), (RESIDUAL_YML, 2)], ids=["scratch", "residual"])
def test_hyperparams_parsing(path, n_envs):
    train = _train_module()
    hp = train.read_hyperparams(path, ENV_ID)
    parts = train.split_hyperparams(hp, "ppo")
    assert parts["n_envs"] == n_envs and parts["n_timesteps"] >= 100_000
    assert parts["normalize"]["norm_obs"] and parts["normalize"]["gamma"] == hp["gamma"]
    assert isinstance(parts["model_kwargs"]["policy_kwargs"], dict)
    assert callable(train.schedule("lin_3e-4")) and train.schedule("lin_3e-4")(0.5) == pytest.approx(1.5e-4)
    assert train.parse_overrides(["n_envs:1", "learning_rate:1e-4"]) == {"n_envs": 1, "learning_rate": 1e-4}


REGISTRATION_CHECK = r"""
import importlib, sys, yaml
import gymnasium as gym
assert "Huminitive-PickPlace-v0" not in gym.registry
importlib.import_module("huminitive_env")          # what --gym-packages huminitive_env does
spec = gym.spec("Huminitive-PickPlace-v0")
assert isinstance(spec.entry_point, str) and spec.entry_point.startswith("huminitive_env."), spec.entry_point
assert spec.max_episode_steps == 600
env = spec.make(object="egg")                        # rl-zoo: spec.make(**env_kwargs) inside its workers
env2 = gym.make("Huminitive-PickPlace-v0")
hp = yaml.safe_load(open(sys.argv[1]))["Huminitive-PickPlace-v0"]
for key in ("n_envs", "n_timesteps", "policy", "normalize", "policy_kwargs", "env_wrapper", "env_kwargs"):
    assert key in hp, key
# rl_zoo3.utils.get_wrapper_class: "module.Class" -> importlib.import_module(module).Class
for item in hp["env_wrapper"]:
    (name, kwargs), = item.items()
    module, _, cls = name.rpartition(".")
    env = getattr(importlib.import_module(module), cls)(env, **kwargs)
eval(hp["policy_kwargs"], {"dict": dict})
eval(hp["normalize"], {"dict": dict})
obs, info = env.reset(seed=0)
obs, r, term, trunc, info = env.step(env.action_space.sample() * 0)
assert obs.shape == env.observation_space.shape and "is_success" in info
if "ResidualBaselineWrapper" in str(hp["env_wrapper"]):
    assert "train_reward_time" in info                # the residual policy's CycleTimeReward
else:                                                 # from scratch: the env's own reward, nothing in between
    assert "train_reward_time" not in info and "residual_action" not in info
print("ok")
"""


@pytest.mark.parametrize("path", [PPO_YML, RESIDUAL_YML], ids=["scratch", "residual"])
def test_rl_zoo_registration_path(path):
    """A fresh interpreter: importing the package by name registers the id with a string entry point."""
    proc = subprocess.run([sys.executable, "-c", REGISTRATION_CHECK, str(path)], cwd=REPO / "tests",
                          env=_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stderr[-3000:]


@pytest.mark.parametrize("path", [PPO_YML, RESIDUAL_YML], ids=["scratch", "residual"])
def test_rl_zoo_wrapper_loader_if_installed(path):
    utils = pytest.importorskip("rl_zoo3.utils")
    import gymnasium as gym

    import huminitive_env  # noqa: F401

    hp = yaml.safe_load(path.read_text())[ENV_ID]
    wrap = utils.get_wrapper_class(hp)
    env = wrap(gym.make(ENV_ID))
    obs, _ = env.reset(seed=1)
    assert np.all(np.isfinite(obs)) and obs.shape == env.observation_space.shape


TQC_YML = REPO / "train" / "hyperparams" / "tqc.yml"
GOAL_ID = "Huminitive-PickPlaceGoal-v0"


def test_tqc_her_hyperparams_parse_to_sb3_objects():
    pytest.importorskip("sb3_contrib")
    from stable_baselines3 import HerReplayBuffer

    train = _train_module()
    hp = train.read_hyperparams(TQC_YML, GOAL_ID)
    parts = train.split_hyperparams(hp, "tqc")
    kw = parts["model_kwargs"]
    assert kw["replay_buffer_class"] is HerReplayBuffer
    assert kw["replay_buffer_kwargs"]["copy_info_dict"] is True   # the env's compute_reward reads info
    assert kw["gamma"] == 0.99   # the env's shaping discount
    assert train.algo_class("tqc").__name__ == "TQC"
    # a HER smoke run is stretched to one finished episode per env, and one too short for that is refused
    parts = train.split_hyperparams(dict(hp, n_timesteps=1000, n_envs=1), "tqc")
    notes = train.shrink_for_smoke(parts, "tqc") + train.stretch_her_start(parts, episode_steps=600)
    assert parts["model_kwargs"]["learning_starts"] == 601 and any("HER" in n for n in notes)
    with pytest.raises(SystemExit, match="HER run needs more than"):
        train.stretch_her_start(train.split_hyperparams(dict(hp, n_timesteps=500, n_envs=1), "tqc"), 600)


@pytest.mark.slow
def test_tqc_her_smoke_run_from_scratch(tmp_path):
    """TQC + HER on the goal env through train/train.py (one env, 100-step episodes, a few updates)."""
    pytest.importorskip("sb3_contrib")
    train = _train_module()
    run = train.main(["--algo", "tqc", "--env", GOAL_ID, "--n-timesteps", "260", "--log-folder", str(tmp_path),
                      "--no-progress-bar", "--eval-freq", "0", "--save-freq", "0",
                      "--params", "n_envs:1", "batch_size:64", "env_kwargs:{object: egg, max_episode_steps: 100}"])
    cfg = yaml.safe_load((run / "config.yml").read_text())
    assert cfg["trained_timesteps"] >= 260 and (run / "last_model.zip").exists()
    import gymnasium as gym
    from sb3_contrib import TQC

    import huminitive_env  # noqa: F401

    env = gym.make(GOAL_ID, object="egg", max_episode_steps=100)
    model = TQC.load(str(run / "last_model.zip"), env=env, device="cpu")   # HER needs the env to load
    assert model.replay_buffer_class.__name__ == "HerReplayBuffer"
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)
    env.close()


def test_initial_action_std_sets_a_fresh_policy_per_dimension_and_keeps_a_resumed_one():
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    import huminitive_env  # noqa: F401
    from huminitive_env.rl.callbacks import InitialActionStd

    model = PPO("MlpPolicy", gym.make(ENV_ID), n_steps=64, batch_size=64, device="cpu", seed=0)
    cb = InitialActionStd([0.1, 0.2, 0.3, 0.4, 0.5])
    cb.init_callback(model)
    cb.on_training_start(locals(), globals())
    assert torch.allclose(model.policy.log_std.exp(), torch.tensor([0.1, 0.2, 0.3, 0.4, 0.5]))
    model.num_timesteps = 1000                      # a resumed model keeps its learned std
    with torch.no_grad():
        model.policy.log_std.fill_(0.0)
    cb.on_training_start(locals(), globals())
    assert torch.all(model.policy.log_std == 0.0)
    with pytest.raises(ValueError, match="entries"):
        model.num_timesteps = 0
        bad = InitialActionStd([0.1, 0.2])
        bad.init_callback(model)
        bad.on_training_start(locals(), globals())
    for std in ([], [0.1, -0.2], [float("nan")]):
        with pytest.raises(ValueError, match="positive"):
            InitialActionStd(std)


def test_scratch_config_names_its_callback_as_rl_zoo_does(smoke_run):
    """ppo.yml's `callback` entry is applied by train.py: the smoke run's policy starts from its std."""
    from stable_baselines3 import PPO

    hp = yaml.safe_load(PPO_YML.read_text())[ENV_ID]
    (name, kwargs), = hp["callback"][0].items()
    assert name == "huminitive_env.rl.callbacks.InitialActionStd"
    std = PPO.load(smoke_run / "last_model.zip", device="cpu").policy.log_std.exp().detach().numpy()
    np.testing.assert_allclose(std, kwargs["std"], rtol=0.05)  # one small update since


def test_baseline_step_count_without_the_aid_keeps_subprocess_workers_alive():
    """A run without BaselineStartReset (ppo_residual.yml on SubprocVecEnv) counts 0 and its workers live on."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import SubprocVecEnv

    train = _train_module()
    venv = SubprocVecEnv([lambda: gym.make("CartPole-v1")] * 2, start_method="fork")
    try:
        assert train.baseline_start_steps(venv) == 0 and train.baseline_start_steps(venv, 7) == 7
        venv.reset()
        venv.step(np.zeros(2, dtype=int))  # the workers still answer
    finally:
        venv.close()


def _learning_curves_module():
    spec = importlib.util.spec_from_file_location("huminitive_learning_curves", REPO / "eval" / "learning_curves.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_learning_curves_interpolate_the_aid_steps(tmp_path):
    lc = _learning_curves_module()
    (tmp_path / "eval_metrics.csv").write_text(
        "timesteps,episodes,baseline_start_steps,env_steps\n100,2,40,140\n200,2,100,300\n")
    got = lc.baseline_steps_at(tmp_path, np.array([0.0, 50.0, 150.0, 200.0, 300.0]))
    np.testing.assert_allclose(got, [0.0, 20.0, 70.0, 100.0, 150.0])  # past the end: the run's mean rate
    assert np.all(lc.baseline_steps_at(tmp_path / "none", np.array([10.0])) == 0)


def test_learning_curves_of_the_smoke_run(smoke_run, tmp_path):
    lc = _learning_curves_module()
    out = tmp_path / "curves.png"
    rows = lc.main([str(smoke_run), "--episodes", "1", "--workers", "1", "--out", str(out)])["rows"]
    assert sorted(r["object"] for r in rows) == ["egg", "tomato"] and all(r["timesteps"] == 256 for r in rows)
    assert all(r["env_steps"] > r["timesteps"] for r in rows)  # ppo.yml's baseline starts are counted
    assert out.is_file() and out.with_suffix(".csv").is_file()
    assert not list(tmp_path.glob(".*")), "temporary files left behind"
