"""Huminitive-PickPlaceGoal-v0: Huminitive-PickPlace-v0 with a goal-conditioned Dict observation (HER)."""

from __future__ import annotations

from typing import Any, Mapping

import inspect

import numpy as np
from gymnasium import error, spaces

from huminitive_env.envs import shaping
from huminitive_env.envs.pick_place import OBS_LAYOUT as PICKPLACE_OBS_LAYOUT
from huminitive_env.envs.pick_place import PickPlaceEnv

__all__ = ["PickPlaceGoalEnv", "OBS_LAYOUT", "REWARD_INPUTS", "goal_geometry", "flat_observation"]

GOAL_DEPENDENT = ("target_pos", "object_to_target")
"""Huminitive-PickPlace-v0 observation entries that hold the goal: they are the desired goal, not
part of ``observation`` (HER replaces the goal of stored transitions, so the observation must
not carry it)."""

OBS_LAYOUT: tuple[tuple[str, int, str], ...] = tuple(e for e in PICKPLACE_OBS_LAYOUT if e[0] not in GOAL_DEPENDENT)
"""``observation`` entries (name, size, unit): Huminitive-PickPlace-v0's without the goal's."""


def _v0_indices() -> tuple[np.ndarray, dict[str, slice]]:
    keep, where, i = [], {}, 0
    for name, n, _ in PICKPLACE_OBS_LAYOUT:
        where[name] = slice(i, i + n)
        if name not in GOAL_DEPENDENT:
            keep.extend(range(i, i + n))
        i += n
    return np.array(keep, dtype=np.intp), where


_KEEP, _V0 = _v0_indices()
N_V0_OBS = sum(n for _, n, _ in PICKPLACE_OBS_LAYOUT)

REWARD_INPUTS: tuple[tuple[str, str], ...] = (
    ("prev_object_x", "m"),
    ("prev_object_y", "m"),
    ("prev_object_z", "m"),
    ("prev_tool_distance", "m"),
    ("prev_grasped", "-"),
    ("prev_intact", "-"),
    ("tool_distance", "m"),
    ("grasped", "-"),
    ("object_speed", "m/s"),
    ("pad_max", "N"),
    ("intact", "-"),
    ("new_damage", "-"),
    ("joint_work", "J"),
)
"""Layout of ``info["reward_inputs"]``: the goal-independent quantities of a step's reward, of the
state before the step (``prev_*``: the object's position, i.e. the previous achieved goal, the
tool-object distance, grasped and intact flags) and after it (tool-object distance, grasped, the
object's speed, the largest pad normal force, intact, damage on this step, joint work this step).
Flags are 0.0 or 1.0."""
_I = {name: k for k, (name, _) in enumerate(REWARD_INPUTS)}
N_INPUTS = len(REWARD_INPUTS)


def goal_geometry(achieved_goal, desired_goal):
    """(horizontal distance [m], height of the achieved above the desired goal [m]), elementwise
    over the leading axes of two (..., 3) arrays of positions [m]."""
    ag, dg = np.asarray(achieved_goal, dtype=np.float64), np.asarray(desired_goal, dtype=np.float64)
    dx = ag[..., 0] - dg[..., 0]
    dy = ag[..., 1] - dg[..., 1]
    return np.sqrt(dx * dx + dy * dy), ag[..., 2] - dg[..., 2]


def flat_observation(obs: Mapping[str, np.ndarray], target_z: float) -> np.ndarray:
    """Huminitive-PickPlace-v0's 59-number observation (float32) for a Dict observation of
    Huminitive-PickPlaceGoal-v0; ``target_z`` is the height of the target marker on the floor [m]
    (v0 reports it in its target position; the desired goal holds the object's resting height)."""
    out = np.empty(N_V0_OBS, dtype=np.float32)
    out[_KEEP] = obs["observation"]
    target = np.array([obs["desired_goal"][0], obs["desired_goal"][1], target_z], dtype=np.float64)
    out[_V0["target_pos"]] = target
    out[_V0["object_to_target"]] = target - np.asarray(obs["achieved_goal"], dtype=np.float64)
    return out


def _inputs(info) -> np.ndarray:
    """``info["reward_inputs"]`` of one info dict, or stacked over a list/array of them (..., N)."""
    def one(i) -> np.ndarray:
        try:
            x = i["reward_inputs"]
        except (KeyError, TypeError, IndexError):
            keys = sorted(i) if isinstance(i, Mapping) else type(i).__name__
            raise ValueError(
                "compute_* needs the info dict that step() returned with the transition (it carries "
                f"'reward_inputs'), got {keys}; with SB3's HerReplayBuffer pass "
                "replay_buffer_kwargs=dict(copy_info_dict=True)") from None
        return np.asarray(x, dtype=np.float64)

    if isinstance(info, Mapping):
        return one(info)
    infos = np.empty(len(info), dtype=object) if isinstance(info, (list, tuple)) else np.asarray(info, dtype=object)
    if isinstance(info, (list, tuple)):
        infos[:] = list(info)
    if infos.size == 0:
        return np.zeros(infos.shape + (N_INPUTS,))
    return np.stack([one(i) for i in infos.reshape(-1)]).reshape(infos.shape + (N_INPUTS,))


class PickPlaceGoalEnv(PickPlaceEnv):
    r"""## Description

    Huminitive-PickPlace-v0 (`PickPlaceEnv`: the same arm, gripper, objects, physics, actions,
    starting state, success and damage) as a goal-conditioned environment with the interface of
    Gymnasium-Robotics' `GoalEnv` (the Fetch tasks'): a Dict observation, and `compute_reward`,
    `compute_terminated` and `compute_truncated` as functions of the achieved goal, a desired
    goal and the step's `info`, vectorised over batches, so that Stable-Baselines3's
    `HerReplayBuffer` can relabel stored transitions with other goals. The goal is where the
    object is to come to rest.

    ## Observation Space

    `Dict`:

    * `observation`: `Box(-inf, inf, (53,), float32)`, Huminitive-PickPlace-v0's observation
      without its goal entries (target position and object-to-target vector, v0's 40-45; the
      rows are v0's, renumbered):

    {observation_table}

    * `achieved_goal`: `Box(-inf, inf, (3,), float64)`, the object's position (world) [m].
    * `desired_goal`: `Box(-inf, inf, (3,), float64)`, the target position [m]: the target's x
      and y on the floor, and for z the height of the object's centre when it rests on the floor
      (so the achieved goal equals the desired goal when the object lies on the target centre).

    Goals are float64 so that `compute_reward` on stored goals reproduces the step reward bit for
    bit. `flat_observation(obs)` rebuilds Huminitive-PickPlace-v0's 59-number observation (for
    the PID baseline or a v0 policy).

    ## Rewards

    Huminitive-PickPlace-v0's reward (dense: potential-based shaping over the stages plus
    success, damage, force and energy terms; or sparse), each term in `info` as `reward_<term>`,
    computed by `compute_reward(achieved_goal, desired_goal, info)`: the object-target distance
    e and the height h of every potential and of success are those of `achieved_goal` against
    `desired_goal` (for the state before the step, `info`'s previous object position against
    `desired_goal`); everything that does not depend on the goal (tool-object distance,
    grasped, the object's speed, pad forces, damage, joint work) comes from
    `info["reward_inputs"]` (layout `REWARD_INPUTS`). With the episode's own goal it equals the
    step's reward, and `compute_terminated` the step's `terminated`, exactly. For another goal
    it is the reward the same transition would have earned under that goal: success (and
    Phi = 0) when the object ends at rest, released and intact, within 2 cm horizontally and
    5 mm vertically of it.

    ## Episode End

    As Huminitive-PickPlace-v0: terminated on success or damage (`compute_terminated`),
    truncated by the registered `max_episode_steps` (600) of the `TimeLimit` wrapper. The
    environment itself never truncates, so `compute_truncated` returns False, as the unwrapped
    step does (Gymnasium-Robotics' convention). SB3's `HerReplayBuffer` keeps the stored
    `terminated` of a relabelled transition; it does not call `compute_terminated`.

    `info` holds Huminitive-PickPlace-v0's entries plus `reward_inputs` (float64, `REWARD_INPUTS`).

    ## Arguments

    Every keyword of Huminitive-PickPlace-v0 (`PickPlaceEnv`).

    ## Version History

    * v0: initial release (MuJoCo 4.0).
    """

    def __init__(self, **kwargs: Any):
        self._goal_prev = np.zeros(6)
        self._inputs_now = np.zeros(N_INPUTS)
        super().__init__(**kwargs)
        n = sum(size for _, size, _ in OBS_LAYOUT)
        box = spaces.Box(-np.inf, np.inf, (n,), np.float32)
        goal = spaces.Box(-np.inf, np.inf, (3,), np.float64)
        self.observation_space = spaces.Dict(observation=box, achieved_goal=goal, desired_goal=goal)
        self._remember_state(self._current_task())

    # ------------------------------------------------------------------ goals and observation
    def _goals(self) -> tuple[np.ndarray, np.ndarray]:
        """(achieved goal, desired goal) of the current state [m], float64 (kinematics current)."""
        d, sim = self.data, self.sim
        qa = sim.object_qadr
        tgt = d.site_xpos[self._target_site]
        return d.qpos[qa:qa + 3].copy(), np.array([tgt[0], tgt[1], sim.object_rest_z])

    def _get_obs(self) -> dict[str, np.ndarray]:
        achieved, desired = self._goals()
        return {"observation": self._flat_obs64()[_KEEP].astype(np.float32),
                "achieved_goal": achieved, "desired_goal": desired}

    def flat_observation(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """Huminitive-PickPlace-v0's observation (59 float32) for a Dict observation of this env,
        bit for bit (:func:`flat_observation` with this model's target height)."""
        return flat_observation(obs, float(self.data.site_xpos[self._target_site][2]))

    # ------------------------------------------------------------------ task and reward
    def _task_dict(self, height, err, *rest) -> dict:
        """v0's task predicates, with e and h from the goals by :func:`goal_geometry` (compute_*'s arithmetic)."""
        err, height = goal_geometry(*self._goals())
        return super()._task_dict(float(height), float(err), *rest)

    def _remember_state(self, task: dict) -> None:
        """The goal-independent inputs of the current state, as the 'before' of the next step."""
        achieved, _ = self._goals()
        self._goal_prev = np.array([*achieved, task["tool_distance"], float(task["grasped"]),
                                    float(task["intact"])])

    def reset_model(self):
        obs = super().reset_model()
        task = self._current_task()
        self._remember_state(task)
        # the reset "transition": from this state to itself, no damage, no work
        self._inputs_now = self._step_inputs(task, False, 0.0)
        return obs

    def _step_inputs(self, task: dict, damaged: bool, energy_j: float) -> np.ndarray:
        return np.concatenate([self._goal_prev, [task["tool_distance"], float(task["grasped"]), task["speed"],
                                                 task["pad_max"], float(task["intact"]), float(damaged), energy_j]])

    def _reward_terms(self, task: dict, phi: dict, new_success: bool, damaged: bool, energy_j: float,
                      terminal: bool) -> dict:
        self._inputs_now = self._step_inputs(task, damaged, energy_j)
        self._remember_state(task)
        terms = self.compute_reward_terms(*self._goals(), {"reward_inputs": self._inputs_now})
        return {k: float(terms[k]) for k in self.reward_terms}

    def _info(self, terms: dict, task: dict, success: bool) -> dict[str, Any]:
        info = super()._info(terms, task, success)
        info["reward_inputs"] = self._inputs_now.copy()
        return info

    # ------------------------------------------------------------------ the GoalEnv interface
    def _evaluate(self, achieved_goal, desired_goal, info):
        """(inputs, success after the step, damaged after the step, terminal after the step)."""
        x = _inputs(info)
        err, height = goal_geometry(achieved_goal, desired_goal)
        intact = x[..., _I["intact"]] > 0.5
        placed = shaping.is_placed(err, height, intact)
        success = shaping.is_success(placed, x[..., _I["object_speed"]], x[..., _I["pad_max"]])
        return x, err, height, placed, success, success | ~intact

    def compute_reward_terms(self, achieved_goal, desired_goal, info) -> dict[str, np.ndarray]:
        """Each reward term (:attr:`reward_terms`) of the transitions ``info`` describes, for the
        goals given; arrays over the leading axes of the goals and of ``info`` (broadcast)."""
        x, err1, h1, placed1, success, terminal = self._evaluate(achieved_goal, desired_goal, info)
        new_damage = x[..., _I["new_damage"]] > 0.5
        pad_max = x[..., _I["pad_max"]]
        if self.reward_mode == "sparse":
            shape = np.broadcast_shapes(np.shape(success), np.shape(new_damage))
            terms = {k: np.zeros(shape) for k in self.reward_terms}
            terms["success"] = terms["success"] + success * 1.0
            terms["damage"] = terms["damage"] - new_damage * 1.0
            return terms
        err0, h0 = goal_geometry(x[..., 0:3], desired_goal)
        intact0 = x[..., _I["prev_intact"]] > 0.5
        phi0 = shaping.stage_potentials(x[..., _I["prev_tool_distance"]], x[..., _I["prev_grasped"]] > 0.5,
                                        shaping.is_placed(err0, h0, intact0), err0, h0)
        phi1 = shaping.stage_potentials(x[..., _I["tool_distance"]], x[..., _I["grasped"]] > 0.5, placed1, err1, h1)
        terms = shaping.shaping_terms(phi0, phi1, terminal, self.gamma)
        terms.update(shaping.task_terms(success, new_damage, pad_max, x[..., _I["joint_work"]]))
        return terms

    def compute_reward(self, achieved_goal, desired_goal, info):
        """The reward of the transitions ``info`` describes (one info dict, or a list/array of them
        as HerReplayBuffer passes), for the goals given ((3,) or (..., 3) [m]): a float for one
        transition, else a float64 array. With the episode's goal it equals the step's reward."""
        terms = self.compute_reward_terms(achieved_goal, desired_goal, info)
        total = 0.0
        for k in self.reward_terms:  # the order PickPlaceEnv.step sums them in
            total = total + terms[k]
        return float(total) if np.ndim(total) == 0 else np.asarray(total, dtype=np.float64)

    def compute_terminated(self, achieved_goal, desired_goal, info):
        """Success under the given goal, or damage: a bool, or a bool array over a batch."""
        terminal = self._evaluate(achieved_goal, desired_goal, info)[-1]
        return bool(terminal) if np.ndim(terminal) == 0 else np.asarray(terminal, dtype=bool)

    def compute_truncated(self, achieved_goal, desired_goal, info):
        """False (the TimeLimit wrapper truncates, not the environment): a bool, or a bool array."""
        shape = np.broadcast_shapes(np.shape(achieved_goal)[:-1], np.shape(desired_goal)[:-1],
                                    np.shape(_inputs(info))[:-1])
        return False if shape == () else np.zeros(shape, dtype=bool)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = super().reset(seed=seed, options=options)
        for key in ("observation", "achieved_goal", "desired_goal"):  # GoalEnv's contract
            if key not in self.observation_space.spaces:
                raise error.Error(f"GoalEnv requires the {key!r} key in the observation space")
        return obs, info

    # ------------------------------------------------------------------ pickling
    def _physics_state(self) -> dict:
        s = super()._physics_state()
        s["goal"] = (self._goal_prev.copy(), self._inputs_now.copy())
        return s

    def _restore_physics(self, s: dict) -> None:
        super()._restore_physics(s)
        prev, now = s["goal"]
        self._goal_prev, self._inputs_now = prev.copy(), now.copy()


def _observation_table() -> str:
    """The ``observation`` table: Huminitive-PickPlace-v0's docstring rows without the goal's,
    renumbered (one source for the shared rows; tests/test_env_goal.py checks the result)."""
    doc = inspect.cleandoc(PickPlaceEnv.__doc__)
    section = doc.split("## Observation Space", 1)[1].split("\n## ", 1)[0]
    header, sep, *rows = [ln.strip() for ln in section.splitlines() if ln.strip().startswith("|")]
    out, i = [header, sep], 0
    for (name, n, _), row in zip(PICKPLACE_OBS_LAYOUT, rows, strict=True):
        if name not in GOAL_DEPENDENT:
            cells = [c.strip() for c in row.strip("|").split("|")]
            out.append("| " + " | ".join([str(i) if n == 1 else f"{i}-{i + n - 1}", *cells[1:]]) + " |")
            i += n
    return "\n    ".join(out)


PickPlaceGoalEnv.__doc__ = PickPlaceGoalEnv.__doc__.replace("{observation_table}", _observation_table())
