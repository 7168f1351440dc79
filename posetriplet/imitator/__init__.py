"""The imitator I: a PD-controlled humanoid with residual root force imitating references.

Modules: :mod:`.task_config` (the ``imitator`` config section), :mod:`.task` (one task
definition, vectorised), :mod:`.batched_env` (TorchRL env over ``mujoco.batch.Batch``),
:mod:`.dmc_env` (the same task as a dm_control environment), :mod:`.trajectories`
(round-0 random root paths), :mod:`.baseline` (the no-learning PD + root-wrench
controller). Nothing heavy is imported here.
"""
