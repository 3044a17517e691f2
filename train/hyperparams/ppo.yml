# PPO from scratch, rl-baselines3-zoo format (keyed by env id): no baseline anywhere in the action
# path. Read by train/train.py (the default --algo ppo file) and by
#   python -m rl_zoo3.train --algo ppo --env Huminitive-PickPlace-v0 --gym-packages huminitive_env -conf train/hyperparams/ppo.yml
# The shipped residual policy's settings are in ppo_residual.yml.
#
# The reward is the env's own dense reward (potential-based stage shaping, success +50, damage
# -100, gamma 0.99 = the agent's discount, so the shaping leaves the optimal policy unchanged).
# Exploration aid (docs/training.md): huminitive_env.rl.BaselineStartReset starts 3/4 of the
# training episodes inside a phase of the PID baseline's cycle (descend, grasp, lift, transport,
# lower or release, equally likely, up to 40 steps into it; Popov et al. 2017: starts along a
# demonstration). The trained policy acts alone; train/train.py evaluates it from the env's own
# reset (the wrapper is training_only). rl_zoo3 applies env_wrapper to its evaluation env as
# well and wraps its Monitor inside it, so the zoo's evaluation and episode statistics include
# baseline starts: judge a zoo run with eval/evaluate.py or eval/learning_curves.py.
# Exploration noise per action (huminitive_env.rl.callbacks.InitialActionStd, a zoo `callback`):
# std 0.15 on the joint-target changes, 0.4 on the grip. One std for all five cannot serve both
# (python eval/exploration_noise.py, 12 episodes per cell): from release starts std 0.22 never
# opened the hand (0/12 successes; 0.4 on the grip: 3/12), and std 0.5 on the grip dropped and
# damaged the object in transport 12/12 (docs/training.md). The callback overrides
# log_std_init below, which only sets the shape SB3 builds.
Huminitive-PickPlace-v0:
  n_envs: 4
  n_timesteps: !!float 3e6
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True)"
  env_kwargs:
    object: random
  env_wrapper:
    - huminitive_env.rl.BaselineStartReset:
        probability: 0.75
        max_offset_steps: 40
  callback:
    - huminitive_env.rl.callbacks.InitialActionStd:
        std: [0.15, 0.15, 0.15, 0.15, 0.4]
  n_steps: 512
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-1.5, ortho_init=True, net_arch=dict(pi=[256, 256], vf=[256, 256]))"
