# Random search over open-loop MLPs (input: time modulo 1 s); a control (the paper runs no random search).
# Run:  hexrl train configs/random_search/open_loop.yaml [key=value ...]
seed: 0
total_frames: 20_000_000      # 300 generations of 200 policies x 333 frames
env:
  controller: open_loop
  num_envs: 200               # open-loop episodes run in one physics call whatever N is
algorithm:
  name: random_search
  hidden: [4, 4]              # one of the paper's open-loop PPO nets (hexapod-facts §4)
  population_size: 200
  param_range: 5.0             # U(-5, 5): with [-1, 1] the clock-driven gaits stay weak (see README)
checkpoint:
  every: 2_000_000
  keep: 3
evaluation:
  every: 2_000_000
  episodes: 1
