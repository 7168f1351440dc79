# The default CPU profile: sized for a 2-core laptop-class machine.
seed: 0
ppo:
  collector: {num_envs: 64, steps_per_env: 64}
  network: {hidden: [256, 256]}
  optim: {epochs: 4, minibatch_size: 1024}
  budget: {total_frames: 2000000}
