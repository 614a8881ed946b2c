algorithm:
  hidden:
  - 4
  - 5
  collector: Collector
  collector_workers: 2
  population_size: 200
  param_range: 1.0
  name: random_search
plugins: []
seed: 3
total_frames: 799200
run_dir: /work/studies/closed_loop_laptop_search/final/random_search/base/seed3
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
early_stop:
  max_seconds: null
  metric: null
  threshold: null
  mode: max
