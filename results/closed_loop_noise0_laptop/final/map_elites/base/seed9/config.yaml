algorithm:
  hidden:
  - 4
  - 5
  collector: auto
  collector_workers: 2
  samples: 1
  bins: 4
  batch_size: 200
  initial_batches: 2
  mutation: polynomial
  mutation_rate: 0.188637
  eta: 10.0
  sigma: 0.05
  sigma_iso: 0.01
  sigma_line: 0.2
  param_range: 1.0
  low_spread: false
  qd_offset: 0.0
  name: map_elites
plugins: []
seed: 9
total_frames: 1998000
run_dir: /work/study_src/studies/closed_loop_noise0-laptop/final/map_elites/base/seed9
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
  image_every: 2000000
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
