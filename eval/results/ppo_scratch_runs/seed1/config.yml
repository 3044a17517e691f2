env_id: Huminitive-PickPlace-v0
algo: ppo
seed: 1
n_timesteps: 3000000
hyperparams_source: /work/main/train/hyperparams/ppo.yml
hyperparams:
  n_envs: 4
  n_timesteps: 3000000.0
  policy: MlpPolicy
  normalize: dict(norm_obs=True, norm_reward=True)
  env_kwargs:
    object: random
  env_wrapper:
  - huminitive_env.rl.BaselineStartReset:
      probability: 0.75
      max_offset_steps: 40
  callback:
  - huminitive_env.rl.callbacks.InitialActionStd:
      std:
      - 0.15
      - 0.15
      - 0.15
      - 0.15
      - 0.4
  n_steps: 512
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: dict(log_std_init=-1.5, ortho_init=True, net_arch=dict(pi=[256, 256],
    vf=[256, 256]))
adjustments: []
resumed_from: null
args:
  algo: ppo
  env: Huminitive-PickPlace-v0
  hyperparams_file: null
  params: []
  n_timesteps: -1
  log_folder: /work/runs/scratch
  run_name: ppo_seed1
  seed: 1
  resume: null
  time_budget_s: 4800.0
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
  verbose: 0
versions:
  python: 3.11.7
  stable_baselines3: 2.9.2
  torch: 2.13.0+cpu
  gymnasium: 1.4.0
  mujoco: 4.0.1
  numpy: 2.4.6
command: python train/train.py --algo ppo --seed 1 -f /work/runs/scratch --run-name
  ppo_seed1 --vec-env dummy --eval-freq 50000 --eval-episodes 10 --time-budget-s 4800
  --no-progress-bar -v 0
trained_timesteps: 651268
final_timesteps: 651268
wall_time_s: 4823.6
interrupted: false
stopped_by_time_budget: true
steps_per_s: 135.0
baseline_start_steps: 280721
