"""eval/evaluate.py: the shipped policy and the PID baseline on a few episodes; the --json contract;
the residual wrapper and the evaluation adapter agree."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import huminitive_env  # noqa: E402,F401
from huminitive_env.baseline import PIDBaselinePolicy  # noqa: E402
from huminitive_env.evaluation import run_episode  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
EVALUATE = REPO / "eval" / "evaluate.py"
SHIPPED = REPO / "policies" / "ppo_residual"
SCRATCH = REPO / "policies" / "ppo_scratch"
ENV_ID = "Huminitive-PickPlace-v0"
METRICS = ("episodes", "success_rate", "success_rate_ci95", "broken", "broken_rate", "broken_rate_ci95", "bruised",
           "bruised_rate", "bruised_rate_ci95", "cycle_time_s", "cycle_time_s_ci95", "placement_error_m",
           "placement_error_m_ci95", "peak_contact_force_n", "peak_contact_force_n_ci95", "joint_energy_j",
           "joint_energy_j_ci95")


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    env.setdefault("MUJOCO_GL", "egl")
    return env


@pytest.fixture(scope="module")
def default_eval(tmp_path_factory):
    """No policy arguments: the shipped policies and the PID baseline; robustness at one factor."""
    out = tmp_path_factory.mktemp("eval")
    cmd = [sys.executable, str(EVALUATE), "--episodes", "2", "--robustness", "--factors", "0.7", "--out", str(out),
           "--json"]
    proc = subprocess.run(cmd, cwd=REPO, env=_env(), capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(proc.stdout), out


def test_shipped_policy_files():
    for folder in (SHIPPED, SCRATCH):
        for name in ("model.zip", "vecnormalize.pkl", "config.yml", "command.txt"):
            assert (folder / name).is_file(), folder / name
        assert sum((folder / n).stat().st_size for n in ("model.zip", "vecnormalize.pkl")) < 2_500_000, folder


def test_scratch_policy_acts_alone():
    """policies/ppo_scratch: no baseline in the action path, only training-only wrappers in its config."""
    from huminitive_env.rl.policy import load_config, load_policy, parse_wrappers

    pol = load_policy(SCRATCH / "model.zip")
    assert pol.controller is None and pol.model.observation_space.shape == (59,)
    wrappers = parse_wrappers(load_config(SCRATCH / "config.yml")["hyperparams"].get("env_wrapper"))
    assert wrappers and all(getattr(cls, "training_only", False) for cls, _ in wrappers)
    # on the plain env, deterministic: two runs of one seed are the same episode
    env = gym.make(ENV_ID, object="egg")
    a, b = run_episode(env, pol, seed=7), run_episode(env, load_policy(SCRATCH / "model.zip"), seed=7)
    assert repr(a) == repr(b)  # field by field, bit for bit (repr round-trips floats; NaN == NaN here)


def test_json_is_keyed_by_policy_then_object_then_metric(default_eval):
    data, _ = default_eval
    nominal = {k for k in data if "@" not in k}
    assert nominal == {"pid_baseline", "ppo_residual", "ppo_scratch"}
    conds = {"friction_x0.7", "pads_x0.7", "both_x0.7"}
    assert {k for k in data if "@" in k} == {f"{p}@{c}" for p in nominal for c in conds}
    for policy, per_object in data.items():
        assert set(per_object) == {"egg", "tomato"}, policy
        for obj, m in per_object.items():
            assert set(METRICS) <= set(m), (policy, obj, set(METRICS) - set(m))
            assert m["episodes"] == 2
            assert 0.0 <= m["success_rate"] <= 1.0
            lo, hi = m["success_rate_ci95"]
            assert 0.0 <= lo <= m["success_rate"] <= hi <= 1.0
    # The baseline completes the cycle; the paired comparison is there for the learned policy.
    for obj in ("egg", "tomato"):
        assert data["pid_baseline"][obj]["success_rate"] == 1.0
        assert data["pid_baseline"][obj]["broken"] == 0 and data["pid_baseline"][obj]["bruised"] == 0
        assert "cycle_time_vs_baseline_s" in data["ppo_residual"][obj]


def test_outputs_written(default_eval):
    data, out = default_eval
    for name in ("summary.md", "summary.csv", "results.json", "episodes.csv", "bars.png", "robustness.png",
                 "trajectory.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert json.loads((out / "results.json").read_text()) == data
    md = (out / "summary.md").read_text()
    assert "| pid_baseline | egg |" in md and "Perturbed physics `pads_x0.7`" in md
    rows = (out / "summary.csv").read_text().splitlines()
    assert rows[0].startswith("condition,joint_friction_scale,pad_scale,policy,object,episodes,success_rate")
    assert len(rows) == 1 + 4 * 3 * 2  # conditions x policies x objects
    assert len((out / "episodes.csv").read_text().splitlines()) == 1 + 4 * 3 * 2 * 2  # ... x episodes
    assert not list(out.glob(".*")), "temporary files left behind"


def test_zero_residual_is_the_baseline():
    from huminitive_env.rl import ResidualBaselineWrapper

    env = gym.make(ENV_ID, object="tomato")
    base = run_episode(env, PIDBaselinePolicy(), seed=3)
    class ZeroResidual:
        def predict(self, obs, deterministic=True):
            return np.zeros(5, np.float32), None

    res = run_episode(ResidualBaselineWrapper(gym.make(ENV_ID, object="tomato")), ZeroResidual(), seed=3)
    assert (res.steps, res.cycle_time_s, res.placement_error_m) == (base.steps, base.cycle_time_s,
                                                                    base.placement_error_m)


def test_adapter_matches_wrapped_env_rollout():
    """SB3Policy on the plain env == the model acting in its training wrapper (same seed)."""
    from huminitive_env.rl import ResidualBaselineWrapper, load_policy

    pol = load_policy(SHIPPED / "model.zip")
    assert pol.controller is not None and pol.vecnormalize is not None
    r = run_episode(gym.make(ENV_ID, object="egg"), pol, seed=11)
    w = ResidualBaselineWrapper(gym.make(ENV_ID, object="egg"), scale=pol.controller.scale)
    obs, _ = w.reset(seed=11)
    steps = 0
    while True:
        x = pol.vecnormalize.normalize_obs(obs[None]).astype(np.float32)
        a, _ = pol.model.predict(x, deterministic=True)
        obs, _, term, trunc, info = w.step(a[0])
        steps += 1
        if term or trunc:
            break
    assert (steps, info["cycle_time"], info["is_success"]) == (r.steps, r.cycle_time_s, r.success)


def test_bad_arguments_fail_cleanly(tmp_path):
    proc = subprocess.run([sys.executable, str(EVALUATE), str(tmp_path / "missing.zip"), "--out", str(tmp_path)],
                          cwd=REPO, env=_env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode != 0 and "not found" in proc.stderr
    assert not list(tmp_path.iterdir())
