# MAP-Elites over closed-loop MLPs (input: the 18 joint angles) with the paper's selected
# settings: hidden [4, 5], mutation rate 0.188637, base 4 (4,096 cells), 24,001 generations.
# Run:  hexrl train configs/map_elites/closed_loop.yaml total_frames=3e6   (a short run)
seed: 0
total_frames: 1_598_599_800   # (24,001 + 2) x 200 x 333: the paper's full budget
env:
  controller: closed_loop
  num_envs: 200               # the whole generation steps together
  reset_noise_scale: 0.1      # the PPO code's default (ppo_cpp); the paper states no reset noise
algorithm:
  name: map_elites
  hidden: [4, 5]
  bins: 4
  batch_size: 200
  initial_batches: 2
  mutation: polynomial
  mutation_rate: 0.188637
  eta: 10.0
log:
  image_every: 2_000_000
checkpoint:
  every: 10_000_000
evaluation:
  every: 2_000_000
  episodes: 8                 # 8 noisy starts, the same ones at every evaluation
