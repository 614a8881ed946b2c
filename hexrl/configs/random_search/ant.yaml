# Random search on Gymnasium's Ant (hexrl.envs.AntEnv): a control for MAP-Elites and PPO on the
# same task, with configs/map_elites/ant.yaml's network and budget (hexrl's choices).
# Run:  hexrl train configs/random_search/ant.yaml
seed: 0
total_frames: 3_000_000       # 60 generations of 200 policies x 250 frames
env:
  name: ant
  controller: closed_loop
  num_envs: 200
algorithm:
  name: random_search
  hidden: [8, 8]
  population_size: 200
  param_range: 1.0
checkpoint:
  every: 1_000_000
evaluation:
  every: 500_000
  episodes: 1
