# Random search over closed-loop MLPs (input: the 18 joint angles); a control (the paper runs no random search).
# Run:  hexrl train configs/random_search/closed_loop.yaml [key=value ...]
seed: 0
total_frames: 20_000_000      # 300 generations of 200 policies x 333 frames
env:
  controller: closed_loop
  num_envs: 200               # the whole population steps together
  reset_noise_scale: 0.1      # the PPO code's default (ppo_cpp); the paper states no reset noise
algorithm:
  name: random_search
  hidden: [4, 5]              # the paper's closed-loop net: 209 parameters
  population_size: 200
  param_range: 1.0
checkpoint:
  every: 2_000_000
  keep: 3
evaluation:
  every: 2_000_000
  episodes: 8                 # 8 noisy starts, the same ones at every evaluation
