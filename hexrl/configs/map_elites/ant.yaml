# MAP-Elites on Gymnasium's Ant (hexrl.envs.AntEnv, the task QD papers call ant-uni): closed-loop
# MLPs from the 8 joint angles to the 8 motor controls, a 4-D archive of per-foot ground-contact
# fractions. Not the paper's experiment (the paper has only the hexapod): every setting here is
# hexrl's choice, the hexapod's closed-loop MAP-Elites settings where they carry over.
# Run:  hexrl train configs/map_elites/ant.yaml            (3 M frames, a few minutes on 2 cores)
seed: 0
total_frames: 3_000_000       # 60 batches of 200 x 250 frames: the random start and 58 generations
env:
  name: ant                   # 250 control steps of 50 ms per episode, 4 legs, 8 joints
  controller: closed_loop
  num_envs: 200               # the whole generation is one collected batch
algorithm:
  name: map_elites
  hidden: [8, 8]              # 216 parameters, about the hexapod's closed-loop 209
  bins: 5                     # 5^4 = 625 cells (QDax's ant-uni examples use finer grids and more frames)
  batch_size: 200
  initial_batches: 2
  mutation: polynomial
  mutation_rate: 0.188637     # the paper's closed-loop hexapod rate, carried over
  eta: 10.0
  param_range: 1.0
log:
  image_every: 1_000_000
  elites_every: 500_000
checkpoint:
  every: 1_000_000
evaluation:
  every: 500_000
  episodes: 1                 # no reset noise: every episode of a policy is the same
