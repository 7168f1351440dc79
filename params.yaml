# The profile every stage of `dvc repro` runs with (configs/<profile>.yaml):
# smoke (seconds), default (2-core CPU), paper (the paper's sizes).
profile: default
