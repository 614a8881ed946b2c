# MAP-Elites over open-loop MLPs (input: time modulo 1 s) with the paper's selected settings:
# hidden [4, 4], mutation rate 0.0891977, base 4 (4,096 cells), 3,825 generations of 200.
# Run:  hexrl train configs/map_elites/open_loop.yaml total_frames=3e6   (a short run)
seed: 0
total_frames: 254_878_200     # (3,825 + 2) x 200 x 333: the paper's full budget
env:
  controller: open_loop
  num_envs: 200               # open-loop episodes run in one physics call whatever N is
algorithm:
  name: map_elites
  hidden: [4, 4]
  bins: 4
  batch_size: 200
  initial_batches: 2          # sferes2's qd branch starts from 2 x 200 random individuals
  mutation: polynomial
  mutation_rate: 0.0891977
  eta: 10.0
  param_range: 5.0            # genes map to [-5, 5]: with [-1, 1] the gaits stay weak (README)
log:
  image_every: 2_000_000      # the archive picture in TensorBoard
checkpoint:
  every: 10_000_000
evaluation:
  every: 2_000_000
