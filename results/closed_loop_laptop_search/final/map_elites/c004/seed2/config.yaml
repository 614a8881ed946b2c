algorithm:
  hidden:
  - 3
  - 4
  collector: auto
  collector_workers: 2
  samples: 1
  bins: 5
  batch_size: 200
  initial_batches: 2
  mutation: polynomial
  mutation_rate: 0.08696678592439022
  eta: 10.0
  sigma: 0.05
  sigma_iso: 0.01
  sigma_line: 0.2
  param_range: 1.0
  low_spread: false
  qd_offset: 0.0
  name: map_elites
plugins: []
seed: 2
total_frames: 799200
run_dir: /work/main/results/closed_loop_laptop_search/final/map_elites/c004/seed2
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
