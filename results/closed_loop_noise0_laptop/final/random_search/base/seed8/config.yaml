algorithm:
  hidden:
  - 4
  - 5
  collector: auto
  collector_workers: 2
  samples: 1
  population_size: 200
  param_range: 1.0
  name: random_search
plugins: []
seed: 8
total_frames: 1998000
run_dir: /work/study_src/studies/closed_loop_noise0-laptop/final/random_search/base/seed8
env:
  name: hexapod
  controller: closed_loop
  num_envs: 200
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
  every: 1998000
  samples: 8
  seed: 0
early_stop:
  max_seconds: null
  metric: null
  threshold: null
  mode: max
