# PPO on closed-loop MLPs (input: the 18 joint angles) with the paper's selected settings:
# hidden [5, 5], clip 0.27059, learning rate 1.52e-5, no entropy bonus, 10 epochs of
# 32 minibatches over batches of 32 Ki frames, γ 0.99, λ 0.95.
# Run:  hexrl train configs/ppo/closed_loop.yaml total_frames=3e6   (a short run)
#       hexrl train configs/ppo/gym_mujoco.yaml env=gym:Hopper-v5   (any Gymnasium env)
seed: 0
total_frames: 1_598_599_800   # the closed-loop budget MAP-Elites gets: (24,001 + 2) x 200 x 333
env:
  controller: closed_loop
  num_envs: 512               # 512 x 64 steps, staggered (below); the lab's committed run (ppo_cpp) used 1 env
  reset_noise_scale: 0.1      # the PPO code's default (ppo_cpp); the paper states no reset noise
algorithm:
  name: ppo
  hidden: [5, 5]
  frames_per_batch: 32768
  num_minibatches: 32
  num_epochs: 10
  learning_rate: 1.52e-5
  clip_epsilon: 0.27059       # also the value-clipping range, as in the lab's code
  value_coeff: 0.5
  entropy_coeff: 0.0
  gamma: 0.99
  lmbda: 0.95
  max_grad_norm: 0.5
  adam_eps: 1.0e-5
  log_std_init: 0.0
  bootstrap_truncated: false  # the lab's code: the 5 s limit is terminal; true is correct
  normalize_observations: true
  normalize_rewards: true
  staggered_starts: true      # hexrl's: env i's first episode is cut at 333 - floor(333 i / 512)
                              # steps, so every batch sees each step of the 5 s episode ~98 times
  compile: true               # torch.compile of the update (hexrl's speed, not the paper's)
  # collector: auto (the default) steps the env in hexrl's TaskCollector, bitwise TorchRL's
  # Collector (collector: Collector) and faster.
checkpoint:
  every: 10_000_000
evaluation:
  every: 2_000_000
  episodes: 8                 # the Gaussian's mean, from 8 noisy starts, the same every time
