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
  # physics auto: MuJoCo Warp where torch sees CUDA and the warp extra is installed
  # (pip install 'posetriplet[warp]'), else mujoco.batch (docs/imitator.md, "Physics backends").
  humanoid: {timestep: 0.0022222222222222222}
  env: {substeps: 15, num_threads: 0, physics: auto}
# VideoPose3D's sizes: width 1024, receptive field 243, batch 1024.
# All cores (the paper's sizes are for a GPU or a many-core machine, not a shared laptop).
estimator: {channels: 1024, filter_widths: [3, 3, 3, 3, 3], num_threads: 0}
train: {steps: 60000, batch_size: 1024, decay_every: 1000, eval_every: 5000, num_threads: 0}
# The paper's mix of heuristic and learned cameras in every round (the default profile keeps
# learned ones for round 0 only: at its budget the camera GAN collapsed to one viewpoint per
# seed, docs/coevolution.md).
project: {cameras_per_sequence: 8, round0_cameras_per_sequence: 0, learned_fraction: 0.5,
          round0_learned_fraction: null, gan_steps: 5000, window: 81, context: 121, gan_channels: 256}
# The hallucinator at a GPU's scale (the paper generated 490-frame sequences); not measured here.
hallucinate:
  model: {width: 256, layers: 4, heads: 8, feedforward: 1024}
  train: {steps: 50000, batch_size: 256, num_threads: 0}
  generate: {num_sequences: 256, sequence_frames: 490}
