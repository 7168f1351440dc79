# The profile every stage of `dvc repro` runs with (configs/<profile>.yaml):
# smoke (seconds), default (2-core CPU), paper (the paper's sizes).
profile: default
# The round graph's shape (after changing it, run `python -m pipeline write`):
# dual-loop rounds (round 0 bootstraps from procedural motion), the first round the
# hallucinator joins (the paper: 2), and which rounds' pairs each round's estimator trains
# on (all: every round so far; current: its own; first+current: round 0's and its own).
rounds: 4
hallucinate_from: 2
train_on: all
# Also train the first hallucinating round without its hallucinated pairs (the ablation row).
ablation: true
# Round k >= 1's estimator starts from round k-1's (measured on round 3: test P1 88.4 mm from
# scratch, 84.9 warm-started).
warm_start: true
# Processes each estimator training stage (train_r*, oracle) runs on, data-parallel under
# torchrun (gloo on CPU, NCCL on CUDA; docs/scale-out.md). 1: one process.
train_processes: 1
# Settings merged over the profile by every stage, e.g. {train: {novel_view_weight: 0.3}}; a
# sweep sets them per experiment: dvc exp run --queue -S overrides.train.steps=500 (docs/scale-out.md).
overrides: {}
