# The default CPU profile: sized for a 2-core laptop-class machine.
seed: 0
ppo:
  collector: {num_envs: 64, steps_per_env: 64}
  network: {hidden: [256, 256]}
  optim: {epochs: 4, minibatch_size: 1024}
  budget: {total_frames: 2000000}
imitator:
  # 1/150 s physics x 5 substeps = 30 Hz control (measured stable, benchmarks/imitator_baseline.py).
  env: {num_threads: 2, max_episode_steps: 300}
# Estimator: a narrow VideoPose3D net (width 256, receptive field 27) that trains in
# minutes on 2 cores; the paper's width 1024 is compute-starved here.
estimator: {channels: 256, filter_widths: [3, 3, 3]}
train: {steps: 3000, batch_size: 512}
project: {cameras_per_sequence: 4, learned_fraction: 0.5, gan_steps: 400}
