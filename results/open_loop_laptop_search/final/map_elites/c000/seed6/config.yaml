algorithm:
  hidden:
  - 2
  - 2
  collector: auto
  collector_workers: 2
  samples: 1
  bins: 5
  batch_size: 200
  initial_batches: 2
  mutation: polynomial
  mutation_rate: 0.21560911170150382
  eta: 10.0
  sigma: 0.05
  sigma_iso: 0.01
  sigma_line: 0.2
  param_range: 5.0
  low_spread: false
  qd_offset: 0.0
  name: map_elites
plugins: []
seed: 6
total_frames: 799200
run_dir: /work/main/results/open_loop_laptop_search/final/map_elites/c000/seed6
env:
  name: hexapod
  controller: open_loop
  num_envs: 200
  backend: mujoco
  device: null
  reset_noise_scale: null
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
  episodes: 1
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
