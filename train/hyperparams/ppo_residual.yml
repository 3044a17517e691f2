# PPO hyperparameters of the shipped residual policy (policies/ppo_residual), rl-baselines3-zoo
# format (keyed by env id). Read by
#   python train/train.py --algo ppo -conf train/hyperparams/ppo_residual.yml
#   python -m rl_zoo3.train --algo ppo --env Huminitive-PickPlace-v0 --gym-packages huminitive_env -conf train/hyperparams/ppo_residual.yml
# (train/hyperparams/ppo.yml, the default, is PPO from scratch.)
#
# The policy is a *residual* policy on top of the PID baseline (docs/training.md):
# env_action = baseline_action + scale * residual; the baseline's state machine runs in
# huminitive_env.rl.ResidualBaselineWrapper. Training uses CycleTimeReward (finish sooner, no
# damage; waypoint shaping is potential-based) and physics randomised by +-30 % (joint friction,
# pad Ks/Rd/Rf/mu) every 4 episodes;
# the evaluation (eval/evaluate.py) uses the env's own is_success on the plain env.
Huminitive-PickPlace-v0:
  n_envs: 2
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True)"
  env_kwargs:
    object: random
  env_wrapper:
    - huminitive_env.rl.PhysicsRandomization:
        friction_range: [0.7, 1.3]
        pad_range: [0.7, 1.3]
        every: 4
    - huminitive_env.rl.ResidualBaselineWrapper:
        scale: [0.5, 0.5, 0.5, 0.5, 0.15]
    - huminitive_env.rl.CycleTimeReward:
        time_penalty: 0.02
        phase_bonus: 1.0
        success_bonus: 10.0
        damage_penalty: 20.0
        force_weight: 0.1
        energy_weight: 0.01
        waypoint_weight: 10.0
        gamma: 0.99
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: 0.03
  policy_kwargs: "dict(log_std_init=-2.0, ortho_init=True, net_arch=dict(pi=[128, 128], vf=[128, 128]))"
