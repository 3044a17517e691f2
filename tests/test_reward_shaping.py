"""The dense reward's best return is the finished task (issue 13, point 1).

The PID baseline finishes the cycle. Two variants of it do not: one lifts the object and holds it
until truncation, one lowers it onto the target and never lets go. Under the dense reward the
finishing baseline must return more than each variant at every episode length from the shortest
at which it finishes (its own episode length) to the longest simulated here (3000 steps, 60 s,
five times the registered 600), undiscounted (what a Monitor reports) and discounted at the env's
gamma; past that the variants' returns only fall (their last steps all cost). A damaging variant
(the full 5 N squeeze that bruises the tomato) returns less than all of them.

Every episode's return at limit N is the sum of its first N step rewards: a step's reward does not
depend on the time limit (tested against gym.make(..., max_episode_steps=N)).

Run from ``tests/`` with ``MUJOCO_GL=egl``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import huminitive_env  # noqa: F401  (registers the environments)
from huminitive_env.baseline import PIDBaselinePolicy
from huminitive_env.baseline_rotate import RotateBaselinePolicy
from huminitive_env.envs import shaping

ENV_ID = "Huminitive-PickPlace-v0"
ROTATE_ID = "Huminitive-PickRotatePlace-v0"
GAMMA = shaping.DEFAULT_GAMMA
LONGEST = {"egg": 3000, "tomato": 1000}
"""Steps simulated per variant episode (the sweep's longest episode length)."""


class Hold:
    """The baseline until it enters ``phase``; from then on it holds still with the grip it last
    used (joint-target deltas 0, roller rate 0): ``"transport"`` = lift and hold, ``"release"`` =
    lower onto the target and never let go."""

    def __init__(self, phase: str, baseline_cls=PIDBaselinePolicy):
        self.phase = phase
        self.baseline = baseline_cls()
        self.hold = None
        self.grip = -1.0

    def predict(self, obs):
        if self.hold is None:
            before = self.baseline.phase
            a = self.baseline.act(obs)
            if self.phase not in (before, self.baseline.phase):
                self.grip = float(a[4])
                return a, None
            self.hold = np.zeros_like(a)
            self.hold[4] = self.grip
        return self.hold, None


class Squeeze(PIDBaselinePolicy):
    """The baseline, but closing with the full 5 N per finger from the grasp on (bruises a tomato)."""

    def predict(self, obs, *args, **kwargs):
        a, state = super().predict(obs, *args, **kwargs)
        if self.phase not in ("approach", "descend"):
            a = a.copy()
            a[4] = 1.0
        return a, state


def run(policy, obj: str, steps: int, env_id: str = ENV_ID, seed: int = 0) -> dict:
    env = gym.make(env_id, object=obj, max_episode_steps=steps)
    try:
        obs, info = env.reset(seed=seed)
        rewards, potentials, infos = [], [info["potential"]], []
        while True:
            obs, r, te, tr, info = env.step(policy.predict(obs)[0])
            rewards.append(r)
            potentials.append(info["potential"])
            infos.append(info)
            if te or tr:
                break
        return {"rewards": np.array(rewards), "potential": np.array(potentials), "terminated": te,
                "truncated": tr, "success": info["is_success"], "damaged": info["object_broken"] or
                info["object_bruised"], "steps": len(rewards), "infos": infos, "last_obs": obs}
    finally:
        env.close()


def returns(ep: dict, lengths: np.ndarray, gamma: float | None = None) -> np.ndarray:
    """The episode's return under each time limit in ``lengths`` (its full return past its end)."""
    r = ep["rewards"] if gamma is None else ep["rewards"] * gamma ** np.arange(ep["steps"])
    cum = np.cumsum(r)
    return cum[np.minimum(lengths, ep["steps"]) - 1]


@pytest.fixture(scope="module")
def episodes():
    out = {}
    for obj in ("egg", "tomato"):
        out[obj, "baseline"] = run(PIDBaselinePolicy(), obj, 600)
        out[obj, "lift_and_hold"] = run(Hold("transport"), obj, LONGEST[obj])
        out[obj, "never_release"] = run(Hold("release"), obj, LONGEST[obj])
    out["tomato", "squeeze"] = run(Squeeze(), "tomato", 600)
    return out


@pytest.mark.parametrize("obj", ["egg", "tomato"])
def test_the_variants_do_what_they_are_named_for(episodes, obj):
    base = episodes[obj, "baseline"]
    assert base["success"] and base["terminated"] and base["steps"] < 400
    for name in ("lift_and_hold", "never_release"):
        ep = episodes[obj, name]
        assert ep["truncated"] and not ep["terminated"] and ep["steps"] == LONGEST[obj], name
        assert not ep["success"] and not ep["damaged"]
    held = episodes[obj, "lift_and_hold"]["infos"][-1]
    assert held["placement_error"] > 0.1 and held["potential"] > 1.5  # still grasped (reach + grasp), far away
    kept = episodes[obj, "never_release"]
    assert kept["infos"][-1]["placement_error"] < 0.02  # at the target ...
    assert np.all(kept["last_obs"][24:27] > 0.5)  # ... and still squeezed: never released
    assert np.max([i["potential"] for i in kept["infos"]]) > 4.8  # it was put down on the target
    squeeze = episodes["tomato", "squeeze"]
    assert squeeze["terminated"] and squeeze["damaged"] and not squeeze["success"]


@pytest.mark.parametrize("obj", ["egg", "tomato"])
@pytest.mark.parametrize("variant", ["lift_and_hold", "never_release"])
def test_finishing_beats_each_variant_at_every_episode_length(episodes, obj, variant):
    base, other = episodes[obj, "baseline"], episodes[obj, variant]
    lengths = np.arange(base["steps"], LONGEST[obj] + 1)  # every limit at which the baseline finishes
    assert lengths[0] <= 400 and 600 in lengths  # the default limit is among them
    for gamma in (None, GAMMA):  # undiscounted, and discounted at the env's gamma
        finished, held = returns(base, lengths, gamma), returns(other, lengths, gamma)
        margin = finished - held
        assert np.all(margin > 0), (gamma, lengths[np.argmin(margin)], margin.min())
    # undiscounted, by a clear margin: more than the largest potential at every length
    assert np.min(returns(base, lengths) - returns(other, lengths)) > shaping.PHI_MAX
    # towards the longest length the variant's return only falls: every step costs about
    # (1 - gamma) Phi, more than the potential still creeps (the held egg rises 5 mm in the
    # closed grip over 35 s, and is then no longer "placed")
    assert np.all(other["rewards"][-500:] < 0.0)


def test_a_step_reward_does_not_depend_on_the_time_limit(episodes):
    """The sweep's premise: an episode cut at N by gym.make's TimeLimit is the first N steps of a
    longer one, rewards bit for bit (truncation is not terminal: Phi is not zeroed there)."""
    base_steps = episodes["egg", "baseline"]["steps"]
    for n in (base_steps, 600):
        cut = run(Hold("release"), "egg", n)
        assert cut["truncated"] and cut["steps"] == n
        np.testing.assert_array_equal(cut["rewards"], episodes["egg", "never_release"]["rewards"][:n])


@pytest.mark.parametrize("obj", ["egg", "tomato"])
def test_returns_obey_the_documented_bounds(episodes, obj):
    """Undiscounted shaping of an episode: gamma Phi(s_T) - Phi(s_0) - (1 - gamma) sum_{0<t<T} Phi(s_t),
    so a non-finishing episode returns at most gamma PHI_MAX - Phi(s_0) at any length and a
    finishing one at least the bonus minus (1 - gamma)(T - 1) PHI_MAX - Phi(s_0), costs aside."""
    for name in ("baseline", "lift_and_hold", "never_release"):
        ep = episodes[obj, name]
        phi, costs = ep["potential"], sum(i["reward_force"] + i["reward_energy"] for i in ep["infos"])
        shaped = sum(sum(i[f"reward_{k}"] for k in shaping.STAGES) for i in ep["infos"])
        telescoped = GAMMA * phi[-1] - phi[0] - (1.0 - GAMMA) * phi[1:-1].sum()
        assert shaped == pytest.approx(telescoped, abs=1e-9)
        if ep["success"]:
            assert phi[-1] == 0.0  # Phi = 0 at the terminal state
            T = ep["steps"]
            assert T <= shaping.guaranteed_horizon(GAMMA)
            floor = shaping.SUCCESS_BONUS - phi[0] - (1.0 - GAMMA) * (T - 1) * shaping.PHI_MAX + costs
            assert ep["rewards"].sum() >= floor
            assert floor > GAMMA * shaping.PHI_MAX - phi[0]  # above every non-finishing episode's ceiling
        else:
            assert np.all(np.cumsum(ep["rewards"]) <= GAMMA * shaping.PHI_MAX - phi[0] + 1e-9)
    assert shaping.guaranteed_horizon(GAMMA) == pytest.approx(902.0)
    assert shaping.SUCCESS_BONUS > shaping.PHI_MAX and shaping.DAMAGE_PENALTY > shaping.SUCCESS_BONUS


def test_damage_returns_least(episodes):
    squeeze = episodes["tomato", "squeeze"]
    lengths = np.arange(squeeze["steps"], 1501)
    assert squeeze["infos"][-1]["reward_damage"] == -shaping.DAMAGE_PENALTY
    for gamma in (None, GAMMA):
        damaged = returns(squeeze, lengths, gamma)
        for name in ("baseline", "lift_and_hold", "never_release"):
            assert np.all(damaged < returns(episodes["tomato", name], lengths, gamma)), (name, gamma)


def test_pick_rotate_place_shares_the_fix():
    """The in-grasp rotation task's reward is shaped the same way (its turn term too): its scripted
    baseline, which turns and places, beats lifting, turning and holding at every length to 1000."""
    base = run(RotateBaselinePolicy(), "tomato", 600, env_id=ROTATE_ID)
    held = run(Hold("transport", RotateBaselinePolicy), "tomato", 1000, env_id=ROTATE_ID)
    assert base["success"] and held["truncated"] and not held["success"]
    lengths = np.arange(base["steps"], 1001)
    for gamma in (None, GAMMA):
        assert np.all(returns(base, lengths, gamma) > returns(held, lengths, gamma))
    assert any(i["reward_turn"] > 0 for i in base["infos"])  # the turn's potential rose


def test_no_shaping_after_the_terminal_state():
    """Phi = 0 at the terminal state: a step taken past the end (undefined in Gymnasium, but it
    must not pay or cost) has zero stage terms."""
    env = gym.make(ENV_ID, object="egg").unwrapped
    try:
        obs, _ = env.reset(seed=0)
        policy = PIDBaselinePolicy()
        while True:
            obs, r, te, tr, info = env.step(policy.predict(obs)[0])
            if te:
                break
        assert info["is_success"] and info["potential"] == 0.0
        obs, r, te, tr, info = env.step(np.zeros(5, np.float32))
        assert te and all(info[f"reward_{k}"] == 0.0 for k in shaping.STAGES) and info["reward_success"] == 0.0
    finally:
        env.close()
