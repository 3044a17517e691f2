"""Defects in the environments that RL users hit (issue 13, point 5), each held by a test.

* ``joint_friction_model="load"``: the joints' friction bound (``model.dof_frictionloss``) is reset
  with the episode, so equal seeds give equal episodes (Gymnasium's ``check_env`` test is in
  test_env.py::test_gymnasium_env_checker);
* ``render_mode="human"`` without a display raises instead of aborting the interpreter in GLFW;
* stepping before ``reset`` and after ``close`` raise;
* an unknown ``object_params`` key or ``camera_name`` raises naming the valid ones.

The packaging and evaluation defects of the same list are in test_extras.py.

Run from ``tests/`` with ``MUJOCO_GL=egl``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import error

import huminitive_env  # noqa: F401  (registers the environments)
from huminitive_env.envs.pick_place import PickPlaceEnv
from huminitive_env.envs.pick_place_goal import PickPlaceGoalEnv
from huminitive_env.envs.pick_rotate_place import PickRotatePlaceEnv
from huminitive_env.params import EGG, TOMATO, ObjectParams

REPO = Path(__file__).resolve().parents[1]
ENV_IDS = ("Huminitive-PickPlace-v0", "Huminitive-PickPlaceGoal-v0", "Huminitive-PickRotatePlace-v0")
CLASSES = (PickPlaceEnv, PickPlaceGoalEnv, PickRotatePlaceEnv)


def _child_env(**changes) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    env.setdefault("MUJOCO_GL", "egl")
    for k, v in changes.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    return env


# ------------------------------------------------------------------ load-dependent friction
def test_load_friction_episode_does_not_depend_on_the_previous_one():
    """The same seed and actions after different earlier episodes give the same rewards (the bound
    in model.dof_frictionloss used to carry over from the previous episode's last step)."""
    acts = np.random.default_rng(0).uniform(-1, 1, (40, 5)).astype(np.float32)

    def episode_after(history_seed: int | None):
        env = gym.make("Huminitive-PickPlace-v0", joint_friction_model="load")
        try:
            if history_seed is not None:
                env.reset(seed=history_seed)
                for a in acts[::-1]:
                    env.step(a)
            env.reset(seed=5)
            frictionloss = env.unwrapped.model.dof_frictionloss.copy()
            out = [env.step(a)[1] for a in acts]
            return frictionloss, out
        finally:
            env.close()

    f0, fresh = episode_after(None)
    f1, after = episode_after(11)
    np.testing.assert_array_equal(f0, f1)
    assert fresh == after


# ------------------------------------------------------------------ human rendering, no display
HUMAN = """
import sys, gymnasium as gym, huminitive_env
from gymnasium import error
try:
    gym.make(sys.argv[1], render_mode="human")
except error.DependencyNotInstalled as exc:
    print("RAISED:", exc)
    sys.exit(3)
print("NO ERROR")
"""


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_human_render_without_display_raises(env_id):
    proc = subprocess.run([sys.executable, "-c", HUMAN, env_id], env=_child_env(DISPLAY=None, WAYLAND_DISPLAY=None),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 3, (proc.returncode, proc.stdout, proc.stderr[-2000:])  # not 134 (SIGABRT)
    assert "needs a display" in proc.stdout and "DISPLAY" in proc.stdout and "rgb_array" in proc.stdout


def test_human_render_with_an_unusable_display_raises():
    """DISPLAY names no server: the window probe fails in its own process, the env raises."""
    proc = subprocess.run([sys.executable, "-c", HUMAN, ENV_IDS[0]],
                          env=_child_env(DISPLAY=":4242", WAYLAND_DISPLAY=None), capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 3, (proc.returncode, proc.stdout, proc.stderr[-2000:])
    assert "opening a GLFW window failed" in proc.stdout and ":4242" in proc.stdout


FULL_CHECK = """
import sys, warnings, gymnasium as gym, huminitive_env
from gymnasium.utils.env_checker import check_env
env = gym.make(sys.argv[1])
assert "human" not in env.unwrapped.metadata["render_modes"]
with warnings.catch_warnings():
    warnings.filterwarnings("ignore", message=".*infinity.*")
    check_env(env.unwrapped)  # with the render checks: every declared render mode is made and rendered
print("ok")
"""


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_full_gymnasium_check_env_without_display(env_id):
    """Gymnasium's full check_env (render checks included) on a headless machine: no abort; the
    instance does not offer "human" there."""
    proc = subprocess.run([sys.executable, "-c", FULL_CHECK, env_id], env=_child_env(DISPLAY=None, WAYLAND_DISPLAY=None),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), (proc.returncode, proc.stderr[-3000:])


# ------------------------------------------------------------------ order of calls
@pytest.mark.parametrize("cls", CLASSES)
def test_step_before_reset_raises(cls):
    env = cls()
    try:
        with pytest.raises(error.ResetNeeded, match="reset"):
            env.step(env.action_space.sample())
        env.reset(seed=0)
        _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
        assert not terminated and not info["object_broken"] and info["peak_contact_force"] < 2.0  # was 6,234 N
    finally:
        env.close()


def test_step_before_reset_raises_after_pickling():
    import pickle

    clone = pickle.loads(pickle.dumps(PickPlaceEnv()))
    with pytest.raises(error.ResetNeeded):
        clone.step(np.zeros(5, np.float32))
    clone.close()


@pytest.mark.parametrize("make", [lambda: PickPlaceEnv(), lambda: gym.make("Huminitive-PickPlace-v0"),
                                  lambda: PickPlaceGoalEnv(), lambda: PickRotatePlaceEnv()])
def test_step_and_reset_after_close_raise(make):
    env = make()
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape, np.float32))
    env.close()
    with pytest.raises(error.ClosedEnvironmentError, match="closed"):
        env.step(np.zeros(env.action_space.shape, np.float32))
    with pytest.raises(error.ClosedEnvironmentError, match="closed"):
        env.reset(seed=0)
    env.close()  # closing twice is harmless


# ------------------------------------------------------------------ keyword checks
def test_unknown_object_params_key_names_it_and_the_valid_ones():
    with pytest.raises(ValueError) as exc:
        gym.make("Huminitive-PickPlace-v0", object_params={"apple": EGG})
    msg = str(exc.value)
    assert "'apple'" in msg and "'egg'" in msg and "'tomato'" in msg and "object_params" in msg


def test_object_params_value_must_be_object_params():
    with pytest.raises(ValueError, match=r"object_params\['egg'\] must be an ObjectParams"):
        PickPlaceEnv(object_params={"egg": {"break_force_n": 3.0}})


def test_partial_object_params_keep_the_other_defaults():
    fragile = ObjectParams("egg", pad_friction_scale=1.25, break_force_n=2.0)
    env = PickPlaceEnv(object="random", object_params={"egg": fragile})
    try:
        assert env.sim.gripper.objects["egg"] is fragile
        assert env.sim.gripper.objects["tomato"] == TOMATO
    finally:
        env.close()
    # and it acts: the baseline's cycle (peak contact 3.4 N on the default egg, which it places
    # intact) cracks an egg that breaks above 2 N (settling on the floor at the start, 1.3 N, does not)
    from huminitive_env.baseline import PIDBaselinePolicy

    env = PickPlaceEnv(object="egg", object_params={"egg": fragile})
    try:
        obs, _ = env.reset(seed=0)
        policy = PIDBaselinePolicy()
        for _ in range(600):
            obs, r, te, tr, info = env.step(policy.predict(obs)[0])
            if te:
                break
        assert te and info["object_broken"] and not info["is_success"]
        assert policy.phase not in ("approach", "descend")
    finally:
        env.close()


def test_unknown_camera_name_lists_the_cameras():
    with pytest.raises(ValueError) as exc:
        gym.make("Huminitive-PickPlace-v0", render_mode="rgb_array", camera_name="top")
    msg = str(exc.value)
    assert "'top'" in msg and "'overview'" in msg


def test_camera_none_is_the_free_camera():
    env = gym.make("Huminitive-PickPlace-v0", render_mode="rgb_array", camera_name=None, width=64, height=48)
    named = gym.make("Huminitive-PickPlace-v0", render_mode="rgb_array", width=64, height=48)
    try:
        env.reset(seed=0)
        named.reset(seed=0)
        free, overview = env.render(), named.render()
        assert free.shape == overview.shape == (48, 64, 3)
        assert np.any(free != overview), "the free camera is not the overview camera"
    finally:
        env.close()
        named.close()
