"""huminitive-env: the Huminitive arm, its joint friction and soft gripper in MuJoCo.

Importing the package registers the Gymnasium environments::

    import gymnasium as gym
    import huminitive_env  # noqa: F401
    env = gym.make("Huminitive-PickPlace-v0", object="egg")
    env = gym.make("Huminitive-PickPlaceGoal-v0")  # Dict observation + compute_reward (HER)
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

if "Huminitive-PickPlace-v0" not in registry:
    register(
        id="Huminitive-PickPlace-v0",
        entry_point="huminitive_env.envs.pick_place:PickPlaceEnv",
        max_episode_steps=600,
    )

if "Huminitive-PickRotatePlace-v0" not in registry:
    register(
        id="Huminitive-PickRotatePlace-v0",
        entry_point="huminitive_env.envs.pick_rotate_place:PickRotatePlaceEnv",
        max_episode_steps=600,
    )

if "Huminitive-PickPlaceGoal-v0" not in registry:
    register(
        id="Huminitive-PickPlaceGoal-v0",
        entry_point="huminitive_env.envs.pick_place_goal:PickPlaceGoalEnv",
        max_episode_steps=600,
    )
