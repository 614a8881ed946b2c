algorithm:
  collector: Collector
  collector_workers: 2
  hidden:
  - 4
  - 4
  population_size: 200
  param_range: 5.0
  name: random_search
plugins: []
seed: 4
total_frames: 799200
run_dir: /work/main/results/open_loop_laptop_search/final/random_search/base/seed4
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
  image_every: null
  elites_every: 133200
  video_every: null
checkpoint:
  every: 399600
  keep: 3
evaluation:
  every: 133200
  episodes: 1
  seed: 0
early_stop:
  max_seconds: null
  metric: null
  threshold: null
  mode: max
