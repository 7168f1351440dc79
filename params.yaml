# The profile every stage of `dvc repro` runs with (configs/<profile>.yaml):
# smoke (seconds), default (2-core CPU), paper (the paper's sizes).
profile: default
# Dual-loop rounds in dvc.yaml (round 0 bootstraps from random root paths); after changing
# it, run `python -m pipeline write`.
rounds: 2
