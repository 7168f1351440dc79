# Tiny budgets for tests and CI: every stage runs in seconds.
base: default
ppo:
  collector: {num_envs: 8, steps_per_env: 16}
  network: {hidden: [64, 64]}
  optim: {epochs: 2, minibatch_size: 64, critic_warmup_batches: 0}
  budget: {total_frames: 256}
  pretrain: {frames: 128, epochs: 2}
bootstrap: {sequences: 4, seconds: 2.0}
imitate:
  rollout_envs: 8
  round0_sequences: 4
  reimitate_frames: 256
imitator:
  env: {num_threads: 1, max_episode_steps: 60}
  trajectory: {seconds: 3.0}
estimator: {channels: 32, filter_widths: [3, 3]}
# One thread: the tests run two smoke graphs side by side on two cores.
train: {steps: 6, batch_size: 16, eval_every: 3, unlabeled_batch_size: 8, num_threads: 1}
project: {cameras_per_sequence: 2, round0_cameras_per_sequence: 0, gan_steps: 3, gan_batch_size: 8, gan_channels: 16, window: 16, context: 4}
hallucinate:
  model: {width: 16, heads: 2, feedforward: 32, encoder_width: 8, noise_dim: 4}
  train: {steps: 4, batch_size: 8, gap_max: 8, diversity_samples: 2}
  generate: {num_sequences: 2, sequence_frames: 30, key_interval: 8}
