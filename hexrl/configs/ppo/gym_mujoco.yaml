# PPO on a Gymnasium MuJoCo task with the settings PPO implementations publish their MuJoCo
# results for (PPO2 / Stable-Baselines3 / CleanRL defaults: one env, 2,048 steps per batch,
# 32 minibatches of 64, 10 epochs, [64, 64] tanh nets, learning rate 3e-4 held constant).
# It is how this PPO is checked against others; the hexapod configs are the paper's.
# Run:  hexrl train configs/ppo/gym_mujoco.yaml [env=gym:Hopper-v5]
seed: 0
total_frames: 1_000_000
env:
  name: gym:HalfCheetah-v5
  num_envs: 1
algorithm:
  name: ppo
  hidden: [64, 64]
  frames_per_batch: 2048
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
  bootstrap_truncated: true   # Gymnasium's time limit is not the task's end
  # hexrl's speed settings, not PPO2's: each minibatch's update compiled with torch.compile
  # (needs a C++ compiler; false gives the eager update, the same training in other kernels),
  # and the Gymnasium env stepped by hexrl's GymCollector (collector: auto; Collector is
  # TorchRL's).
  compile: true
checkpoint:
  every: 250_000
evaluation:
  every: 100_000
  episodes: 5
