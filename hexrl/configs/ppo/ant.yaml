# PPO on Gymnasium's Ant (hexrl.envs.AntEnv): the same task and network as
# configs/map_elites/ant.yaml, with PPO2's default settings (hexrl's choices; the paper has no Ant).
# Run:  hexrl train configs/ppo/ant.yaml
seed: 0
total_frames: 3_000_000
env:
  name: ant
  controller: closed_loop
  num_envs: 64                # 64 x 512 steps: every batch holds > 2 episodes of each env
algorithm:
  name: ppo
  hidden: [8, 8]
  frames_per_batch: 32768
  num_minibatches: 32
  num_epochs: 10
  learning_rate: 3.0e-4
  clip_epsilon: 0.2
  value_coeff: 0.5
  entropy_coeff: 0.0
  gamma: 0.99
  lmbda: 0.95
  max_grad_norm: 0.5
  adam_eps: 1.0e-5
  log_std_init: 0.0
  bootstrap_truncated: true   # the 12.5 s limit is not in the observation: bootstrapping is correct
  normalize_observations: true
  normalize_rewards: true
checkpoint:
  every: 1_000_000
evaluation:
  every: 500_000
  episodes: 1                 # the Gaussian's mean; no reset noise, so one episode says it all
