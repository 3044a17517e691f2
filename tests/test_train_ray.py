"""Training at scale (issue 15, point 4), smoke-tested: ``train/tune.py`` runs a Ray Tune ASHA sweep whose trials are
``train/train.py`` runs with their own run folders and writes the best configuration; ``train/train_rllib.py``
trains the unmodified env, by its Gymnasium id, under RLlib's PPO with two env runners for 2000 steps.

Skipped without Ray Tune (``pip install 'huminitive-env[tune]'``) or RLlib (``'huminitive-env[rllib]'``, in an
environment of its own: RLlib 2.61 pins gymnasium 1.2.2). The ``test`` extra includes Tune, so CI runs the Tune
test (33-76 s here). It has no RLlib: ``test_rllib_in_a_venv_of_its_own`` builds that environment (docs/parallel.md's
recipe: torch==2.13.0, then ``.[rllib]``) and runs the RLlib test in it, about 3 min with the install (marker
``rllib_venv``: ``-m "not rllib_venv"`` skips it; ``HUMINITIVE_RLLIB_VENV=DIR`` reuses or keeps the environment in
DIR). Run from ``tests/`` with ``MUJOCO_GL=egl``.
"""

from __future__ import annotations

import csv
import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]


def _env() -> dict:
    return dict(os.environ, MUJOCO_GL="egl", RAY_USAGE_STATS_ENABLED="0")


def _require(module: str) -> None:
    """Skip unless ``module`` imports. Not ``pytest.importorskip``: with ``ray[default]`` but not
    ``ray[tune]`` installed (the test extra), ``import ray.tune`` raises a plain ImportError
    (pandas missing), which importorskip does not skip."""
    try:
        importlib.import_module(module)
    except ImportError as exc:
        pytest.skip(f"{module} does not import ({exc})")


def test_tune_asha_sweep_of_train_py_runs(tmp_path):
    _require("ray.tune")
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "tune"
    proc = subprocess.run([sys.executable, str(REPO / "train" / "tune.py"), "--samples", "2", "--timesteps", "1024",
                           "--eval-freq", "512", "--eval-episodes", "1", "--out", str(out)],
                          env=_env(), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "best trial (mean_reward" in proc.stdout
    with open(out / "trials.csv", newline="") as f:
        trials = list(csv.DictReader(f))
    assert len(trials) == 2 and all(t["status"] == "ok" for t in trials)
    for t in trials:  # each trial is a train.py run with its own folder, evaluated at 512 and 1024 steps
        run = Path(t["run_folder"])
        assert (run / "config.yml").is_file() and (run / "last_model.zip").is_file()  # finished, not cut at max_t
        with open(run / "eval_metrics.csv", newline="") as f:
            assert [int(r["timesteps"]) for r in csv.DictReader(f)][-1] == 1024
        assert f"learning_rate:{float(t['learning_rate'])!r}" in (run / "command.txt").read_text()
    best = yaml.safe_load((out / "best.yml").read_text())["Huminitive-PickPlace-v0"]
    winner = max(trials, key=lambda t: float(t["mean_reward"]))
    assert best["learning_rate"] == float(winner["learning_rate"]) and best["n_steps"] == int(winner["n_steps"])
    assert best["env_wrapper"]  # the rest of ppo.yml's block is kept


def test_rllib_ppo_trains_the_env_by_its_gym_id(tmp_path):
    _require("ray.rllib")
    out = tmp_path / "rllib"
    proc = subprocess.run([sys.executable, str(REPO / "train" / "train_rllib.py"), "--timesteps", "2000",
                           "--env-runners", "2", "--out", str(out)], env=_env(), capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    with open(out / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert int(rows[-1]["env_steps"]) >= 2000 and (out / "checkpoint").is_dir()


def _rllib_here() -> bool:
    try:
        importlib.import_module("ray.rllib.algorithms.ppo")
    except ImportError:
        return False
    return True


@pytest.mark.slow
@pytest.mark.rllib_venv
def test_rllib_in_a_venv_of_its_own(tmp_path):
    """The RLlib smoke test above, in the virtual environment docs/parallel.md tells RLlib users to make (RLlib pins
    gymnasium 1.2.2, this package's own environment has 1.4): created with this Python, torch==2.13.0 (the CPU
    build on these machines' disk, as ``make test`` installs it) and this checkout with the ``rllib`` extra."""
    if _rllib_here():
        pytest.skip("RLlib imports here: test_rllib_ppo_trains_the_env_by_its_gym_id runs it in this environment")
    keep = os.environ.get("HUMINITIVE_RLLIB_VENV")
    venv = Path(keep) if keep else tmp_path / "venv-rllib"
    py = venv / "bin" / "python"

    def run(cmd: list, timeout: float, **kw) -> subprocess.CompletedProcess:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)
        assert proc.returncode == 0, (f"{' '.join(map(str, cmd))} failed (offline? deselect with -m 'not "
                                      f"rllib_venv'):\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}")
        return proc

    if not py.is_file():
        run([sys.executable, "-m", "venv", str(venv)], 120)
        run([str(py), "-m", "pip", "install", "-q", "torch==2.13.0"], 900)
        run([str(py), "-m", "pip", "install", "-q", f"{REPO}[rllib]", "pytest", "pyyaml"], 900)
    versions = run([str(py), "-c", "import gymnasium, ray, torch; print(gymnasium.__version__, ray.__version__, "
                    "torch.__version__)"], 120).stdout.split()
    assert versions[2].startswith("2.13.0"), versions  # not another torch (a CUDA download)
    proc = run([str(py), "-m", "pytest", "-q", "-p", "no:cacheprovider", "-k", "test_rllib_ppo_trains_the_env_by_its",
                str(Path(__file__))], 900, cwd=str(Path(__file__).parent), env=_env())
    assert "1 passed" in proc.stdout and "skipped" not in proc.stdout, proc.stdout[-3000:]  # ran, not skipped
