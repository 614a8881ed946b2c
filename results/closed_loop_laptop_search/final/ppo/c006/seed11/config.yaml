algorithm:
  hidden:
  - 3
  - 4
  frames_per_batch: 32768
  num_minibatches: 32
  num_epochs: 10
  learning_rate: 0.0003892821246591004
  clip_epsilon: 0.27229468681279173
  value_coeff: 0.5
  entropy_coeff: 0.007509107940779163
  gamma: 0.99
  lmbda: 0.95
  max_grad_norm: 0.5
  adam_eps: 1.0e-05
  log_std_init: 0.0
  bootstrap_truncated: false
  normalize_observations: true
  normalize_rewards: true
  staggered_starts: true
  compile: true
  collector: auto
  name: ppo
plugins: []
seed: 11
total_frames: 786432
run_dir: /work/main/results/closed_loop_laptop_search/final/ppo/c006/seed11
env:
  name: hexapod
  controller: closed_loop
  num_envs: 64
  backend: mujoco
  device: null
  reset_noise_scale: 0.1
  contact: any
  num_threads: 1
  backend_options: {}
log:
  tensorboard: true
  metrics_file: true
  progress: false
  image_every: null
  elites_every: 133200
  video_every: null
checkpoint:
  every: 399600
  keep: 3
evaluation:
  every: 133200
  episodes: 8
  seed: 0
reevaluation:
  every: null
  samples: 32
  seed: 0
early_stop:
  max_seconds: null
  metric: null
  threshold: null
  mode: max
