# The paper's sizes (VideoPose3D width 1024, long PPO budgets); needs a GPU or days.
base: default
ppo:
  # The paper's imitator (RFC): 50k samples per iteration, (1024, 512) MLPs, 10 epochs.
  collector: {num_envs: 256, steps_per_env: 196}
  network: {hidden: [1024, 512]}
  optim: {actor_lr: 5.0e-5, critic_lr: 3.0e-4, epochs: 10, minibatch_size: 2048}
  budget: {total_frames: 200000000}
imitator:
  # The paper's 450 Hz physics (15 substeps at 30 Hz); all CPUs for the simulation batch.
  humanoid: {timestep: 0.0022222222222222222}
  env: {substeps: 15, num_threads: 0}
