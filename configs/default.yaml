# The default CPU profile: sized for a 2-core laptop-class machine.
seed: 0
ppo:
  collector: {num_envs: 64, steps_per_env: 64}
  # The paper's (RFC's) exploration scale and actor step size: with std 0.1 a larger actor
  # learning rate moved the policy by KL ~1 per batch (measured); the KL guard stops an epoch early.
  network: {hidden: [256, 256], init_log_std: -2.3}
  optim: {epochs: 4, minibatch_size: 1024, actor_lr: 5.0e-5, target_kl: 0.02, critic_warmup_batches: 3}
  # A loss term pulling the policy's mean residual wrench towards zero (towards its controller's
  # wrench): on held-out clips (benchmarks/imitator_tracking.py, seeds 0-2, two splits) the force
  # is at or below the controller's in 5 of 6 runs (without it: 3 of 6), and in the loop the
  # imitation adds 2.8-3.9 mm less P2 error to the estimates in every round (docs/imitator.md).
  # Its gradient comes from the policy means of the loss's own actor forward (a forward hook).
  loss: {residual_wrench_coeff: 1.0}
  # About 4 minutes of PPO per imitate stage at the measured 1,300-1,950 frames/s, so the
  # four-round demo finishes within an hour; benchmarks/imitator_tracking.py trains 20 min.
  budget: {total_frames: 400000}
  # Without env.base_controller, clone the no-learning controller first: a from-scratch policy
  # cannot learn balance in a CPU budget of minutes (the paper's: thousands of 50k-sample
  # iterations). The default below adds the controller instead, so nothing is cloned.
  pretrain: {frames: 40000}
imitate:
  reimitate_frames: 100000
imitator:
  # 1/150 s physics x 5 substeps = 30 Hz control (measured stable, benchmarks/imitator_baseline.py).
  # The policy corrects the no-learning controller (residual policy learning), whose legs carry
  # the body; the residual root force is capped at 0.5 body weights per axis. On 5 demo clips
  # never trained on (benchmarks/imitator_tracking.py, 4 min, the humanoid's joint armature
  # 0.1, continuous retargeting): P1 39.3 mm, no termination, 0.23 body weights, jitter 0.80x
  # the mocap's (seeds 0-2: 34.6-39.3 mm, 0.19-0.23 bw, against the controller's 41.7 mm,
  # 0.23 bw; cloned policy, root carrying the body: 94.4 mm, 0.89). docs/imitator.md.
  env: {num_threads: 2, max_episode_steps: 300, base_controller: true, root_force_scale: 0.5}
  # The controller's root torque feeds forward half the rate of change of the reference's
  # whole-body angular momentum instead of the pelvis's angular acceleration times a fixed
  # inertia (which lags fast turns by up to 69 degrees). Three seeds on each of two held-out
  # splits against the pelvis feed-forward, side by side: noisy unseen clips 45.0-46.1 and
  # 52.9-59.8 mm from the truth against 50.7-52.2 and 61.7-73.0; clean 32.3-36.4 and 46.4-50.2
  # against 36.2-40.6 and 47.1-50.0 mm (docs/imitator.md, "Feeding the body's angular momentum forward").
  # The yaw share of the orientation PD's damping is integrated implicitly by the physics (damping
  # of the root's rotation) instead of held for a control step, which lets the yaw PD be twice as
  # stiff (1 kg m^2) and the orientation PD faster (2.5 Hz) without going unstable. Three seeds on
  # each held-out split: clean unseen clips 28.3-30.1 and 40.8-43.3 mm against 32.3-36.4 and 46.4-50.2 before
  # (the angular-momentum feed-forward alone), noisy ones 39.3-40.8 and 45.2-49.0 mm from the truth against
  # 45.0-46.1 and 52.9-59.8 (docs/imitator.md, "Implicit yaw damping").
  controller: {leg_support: 1.0, orientation_feedforward: angular_momentum, yaw_inertia: 1.0,
               implicit_yaw_damping: true, orientation_frequency: 2.5}
# Estimator: a narrow VideoPose3D net (width 256, receptive field 27) that trains in
# minutes on 2 cores (the paper's width 1024 is compute-starved here); lr decays to 0.1x.
# Joints the detector is less than 0.7 sure of are interpolated over time before lifting:
# each of four estimators 0.3-0.7 mm P1 closer on the unlabeled clips' hidden 3D (docs/estimator.md).
# From round 1 on, the world motion the imitator gets (and so the humanoid it simulates) has the
# estimates' own mean bone lengths, not Human3.6M S1's: the unlabeled 2D's proportions as the
# estimator sees them (world.body: estimated; round 0 has no estimates and keeps the default body).
# Round 1 retrained on a demo run's stores with it: validation P1 5.1 / 6.0 mm and test P1 3.2 / 5.2
# mm better over two projector draws; a fresh-clone make demo from the same P0: test P1 101.3, 78.7,
# 73.4, 72.7 mm against 101.3, 83.2, 78.1, 76.8 (docs/coevolution.md, "The humanoid's proportions").
estimator: {channels: 256, filter_widths: [3, 3, 3], min_confidence: 0.7, world: {body: estimated}}
# Half a batch of the real unlabeled 2D joins every step (reprojection + bone-length terms):
# measured on round 0, test P1 119.3 -> 114.6 mm and the root error 943 -> 324 mm.
# The novel-view realism term (weight 0.1): round-0 P1 / P2 100.5 / 81.6 -> 96.5 / 71.8 mm
# (0.3: 105.4 / 77.9).
# Every round's pair store drawn equally often (round 1: P1 / P2 92.2 / 69.1 -> 90.9 / 67.9 mm).
# Detector-like noise on the pairs' 2D (train.input_jitter: fit, input_outlier_rate: 0.01;
# estimator/augment.py) is off: in a fresh-clone run with it on, test P1 was the same in rounds
# 0, 2 and 3 and 9 mm worse in round 1; retraining round 1 alone with it gave -1.6 mm on one
# run's stores and +2.3 on another's (docs/coevolution.md, benchmarks/input_noise.py).
# Two torch threads for training: on an idle 2-core AMD EPYC each train_r* took 251-257 s against
# 354-423 on one, and a fresh-clone `make demo` 55.3 min (75.7 with one thread and 3 more stages);
# beside another busy process two threads are slower than one (estimator/threads.py): set
# train.num_threads: 1 there (docs/coevolution.md, "The same seeds, another machine").
# Rounds >= 1 (warm-started) return a moving average of their weights over about the last
# quarter of their steps: retraining rounds 1-3 of a demo run over two seeds, validation P1
# (the unlabeled clips' hidden 3D) 1.0-5.8 mm better in all six pairs; round 0 (from scratch) was
# 13.4-13.6 mm worse with it, so it never averages (docs/estimator.md, benchmarks/train_variants.py).
# Warm-started rounds train 1.5x the steps (3,000; round 0 and the oracle 2,000): retraining round 2
# of a demo run over two seeds, validation P1 / P2 0.4 / 2.3 and 2.7 / 2.5 mm better; round 1: 0.8 / 3.2
# and 2.4 / 2.8 (docs/estimator.md).
train: {steps: 2000, batch_size: 512, decay_every: 200, lr_decay: 0.794, unlabeled_batch_size: 256,
        novel_view_weight: 0.1, balance_stores: true, num_threads: 2, warm_start_averaging: 0.25,
        warm_start_steps_factor: 1.5}
# Eight views of every sequence from round 1 on, four of round 0's procedural motion: with eight,
# round 1's estimates of the unlabeled 2D were 4.0 mm P1 better against their hidden 3D (rounds
# 2-3 of the whole loop: 90.9 / 90.7 against 94.9 / 93.7), while round 0 was not helped
# (docs/coevolution.md, benchmarks/pair_views.py). Learned (GAN) cameras for half of round 0's
# views only: from round 1 on the camera GAN collapses to one viewpoint per seed, and heuristic
# views gave round 1's estimates of the unlabeled 2D 96.4 mm P1 against 106.2 in the whole loop
# (round 1 retrained over five projector draws on two runs' stores: 3.9 mm better on average).
project: {cameras_per_sequence: 8, round0_cameras_per_sequence: 4, learned_fraction: 0.0,
          round0_learned_fraction: 0.5, gan_steps: 400}
# Hallucinator: a 2-layer width-96 transformer predicting a residual over Hermite
# interpolation (docs/hallucinator.md); 48 new 4-second sequences per round (re-imitation keeps
# only sequences without a single termination: of 16 ten-second ones it kept none, measured).
hallucinate:
  model: {kind: delta, width: 96, layers: 2, pose_residual: 0.5}
  train: {steps: 1000, batch_size: 64, gap_max: 30}
  generate: {num_sequences: 48, sequence_frames: 120, key_interval: 30}
