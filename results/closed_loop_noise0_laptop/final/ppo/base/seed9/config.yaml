algorithm:
  hidden:
  - 5
  - 5
  frames_per_batch: 32768
  num_minibatches: 32
  num_epochs: 10
  learning_rate: 1.52e-05
  clip_epsilon: 0.27059
  value_coeff: 0.5
  entropy_coeff: 0.0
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
seed: 9
total_frames: 1966080
run_dir: /work/study_src/studies/closed_loop_noise0-laptop/final/ppo/base/seed9
env:
  name: hexapod
  controller: closed_loop
  num_envs: 512
  backend: mujoco
  device: null
  reset_noise_scale: 0.0
  contact: any
  num_threads: 1
  backend_options: {}
log:
  tensorboard: true
  metrics_file: true
  progress: false
  image_every: null
  elites_every: 333000
  video_every: null
checkpoint:
  every: 666000
  keep: 3
evaluation:
  every: 333000
  episodes: 8
  seed: 0
reevaluation:
  every: 1966080
  samples: 8
  seed: 0
early_stop:
  max_seconds: null
  metric: null
  threshold: null
  mode: max
