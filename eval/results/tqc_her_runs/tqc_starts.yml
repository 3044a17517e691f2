# TQC + HER hyperparameters, rl-baselines3-zoo format (keyed by env id). Read by train/train.py and by
#   python -m rl_zoo3.train --algo tqc --env Huminitive-PickPlaceGoal-v0 --gym-packages huminitive_env -conf train/hyperparams/tqc.yml
#
# From scratch: no baseline anywhere in the action path. The starting point is the zoo's
# FetchPickAndPlace entry (HER 'future' x4, lr 1e-3, tau 0.05), changed for this machine and this task:
#  * gamma 0.99, the env's shaping discount (its dense reward is potential-based with gamma = 0.99:
#    the agent's discount must be the same for the shaping to leave the optimal policy unchanged),
#    and a horizon of ~100 steps (5 s) for a 7 s cycle (the zoo's 0.95 suits 50-step Fetch episodes);
#  * throughput (bench/bench_offpolicy.py): 4 envs stepped together, one update call per 8 steps of
#    each (32 transitions) with 2 gradient steps of batch 512 (an update-to-data ratio of 1/16, the
#    zoo's is 1), 2x256 networks instead of 3x512. Measured: 228 env steps/s, 0.36 x PPO's 638 in
#    the same run; the zoo's settings 1.7 env steps/s (PPO 760 in their run). Whether it learns as
#    well per env step is not yet measured (docs/training.md);
#  * copy_info_dict: the env's compute_reward needs each transition's info (damage, release, the
#    previous state for the shaping); without it SB3 passes empty dicts and the env raises.
Huminitive-PickPlaceGoal-v0:
  n_envs: 4
  n_timesteps: !!float 3e6
  policy: 'MultiInputPolicy'
  env_kwargs:
    object: random
  env_wrapper:
    - huminitive_env.rl.BaselineStartReset:
        probability: 0.75
        max_offset_steps: 40
  buffer_size: 1000000
  learning_starts: 4000
  batch_size: 512
  gamma: 0.99
  learning_rate: !!float 1e-3
  tau: 0.05
  train_freq: 8
  gradient_steps: 2
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: "dict(goal_selection_strategy='future', n_sampled_goal=4, copy_info_dict=True)"
  policy_kwargs: "dict(net_arch=[256, 256], n_critics=2, n_quantiles=25)"
