algorithm:
  hidden:
  - 4
  - 5
  collector: auto
  collector_workers: 2
  samples: 4
  bins: 4
  batch_size: 200
  initial_batches: 1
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
seed: 3
total_frames: 1065600
run_dir: /work/studies/closed_loop_uqd_laptop/final/map_elites_sampling/base/seed3
env:
  name: hexapod
  controller: closed_loop
  num_envs: 200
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
  image_every: 2000000
  elites_every: 532800
  video_every: null
checkpoint:
  every: 532800
  keep: 3
evaluation:
  every: 532800
  episodes: 8
  seed: 0
reevaluation:
  every: 1065600
  samples: 8
  seed: 0
early_stop:
  max_seconds: null
  metric: null
  threshold: null
  mode: max
