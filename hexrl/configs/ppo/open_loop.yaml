# PPO on open-loop MLPs (input: time modulo 1 s, normalised like any observation) with the
# paper's selected settings: hidden [3, 4], clip 0.08458, learning rate 2.7175e-3, entropy
# 1.4938e-4, 10 epochs of 32 minibatches over batches of 32 Ki frames, γ 0.99, λ 0.95.
# Run:  hexrl train configs/ppo/open_loop.yaml total_frames=3e6   (a short run)
seed: 0
total_frames: 254_878_200     # the open-loop budget MAP-Elites gets: (3,825 + 2) x 200 x 333
env:
  controller: open_loop
  num_envs: 64                # 64 x 512 steps: every batch sees every phase of the clock
algorithm:
  name: ppo
  hidden: [3, 4]
  frames_per_batch: 32768
  num_minibatches: 32
  num_epochs: 10
  learning_rate: 2.7175e-3
  clip_epsilon: 0.08458       # also the value-clipping range, as in the lab's code
  value_coeff: 0.5
  entropy_coeff: 1.4938e-4
  gamma: 0.99
  lmbda: 0.95
  max_grad_norm: 0.5
  adam_eps: 1.0e-5
  log_std_init: 0.0
  bootstrap_truncated: false  # the lab's code: the 5 s limit is terminal; true is correct
  normalize_observations: true
  normalize_rewards: true
checkpoint:
  every: 10_000_000
evaluation:
  every: 2_000_000
  episodes: 1                 # open loop without reset noise: every episode is the same
