# Tiny budgets for tests and CI: every stage runs in seconds.
base: default
ppo:
  collector: {num_envs: 8, steps_per_env: 16}
  network: {hidden: [64, 64]}
  optim: {epochs: 2, minibatch_size: 64}
  budget: {total_frames: 256}
imitate:
  rollout_envs: 8
  round0_sequences: 4
imitator:
  env: {num_threads: 1, max_episode_steps: 60}
  trajectory: {seconds: 3.0}
