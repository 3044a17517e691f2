env_id: Huminitive-PickPlaceGoal-v0
algo: tqc
seed: 0
n_timesteps: 3000000
hyperparams_source: tqc_starts.yml
hyperparams:
  n_envs: 4
  n_timesteps: 3000000.0
  policy: MultiInputPolicy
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
  learning_rate: 0.001
  tau: 0.05
  train_freq: 8
  gradient_steps: 2
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: dict(goal_selection_strategy='future', n_sampled_goal=4, copy_info_dict=True)
  policy_kwargs: dict(net_arch=[256, 256], n_critics=2, n_quantiles=25)
adjustments: []
resumed_from: null
args:
  algo: tqc
  env: Huminitive-PickPlaceGoal-v0
  hyperparams_file: tqc_starts.yml
  params: []
  n_timesteps: -1
  log_folder: /work/runs/scratch/tqc
  run_name: tqc_seed0
  seed: 0
  resume: null
  time_budget_s: 9000.0
  eval_freq: 50000
  eval_episodes: 10
  best_by: task
  save_freq: 100000
  vec_env: dummy
  start_method: null
  gym_packages: []
  device: cpu
  torch_threads: 1
  no_progress_bar: true
  verbose: 1
versions:
  python: 3.11.7
  stable_baselines3: 2.9.2
  torch: 2.13.0+cpu
  gymnasium: 1.4.0
  mujoco: 4.0.1
  numpy: 2.4.6
command: python /work/main/train/train.py --algo tqc --env Huminitive-PickPlaceGoal-v0
  -conf tqc_starts.yml -f /work/runs/scratch/tqc --run-name tqc_seed0 --seed 0 --time-budget-s
  9000 --eval-freq 50000 --eval-episodes 10 --save-freq 100000 --vec-env dummy --torch-threads
  1 --no-progress-bar
trained_timesteps: 672592
final_timesteps: 672592
wall_time_s: 9005.4
interrupted: false
stopped_by_time_budget: true
steps_per_s: 74.7
baseline_start_steps: 365603
