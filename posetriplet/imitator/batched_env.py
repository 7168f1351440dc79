"""The imitation task as a batched TorchRL environment over ``mujoco.batch.Batch``.

Interface (what the PPO trainer and the rollout stage code against)::

    from posetriplet.imitator.batched_env import BatchedImitationEnv
    env = BatchedImitationEnv(references, config, num_envs=64, seed=0,
                              device="cpu", mode="train")   # or mode="rollout"

- ``references``: ``list[posetriplet.humanoid.retarget.ReferenceMotion]`` (make them
  with :func:`posetriplet.humanoid.retarget.references_from_motion_set`, which
  sanitises, resamples to ``config.env.control_fps`` and retargets a store's
  ``joints_3d``), or ``None`` for round-0 mode (random root trajectories from
  :mod:`posetriplet.imitator.trajectories`, no reference pose).
- ``config``: :class:`posetriplet.imitator.task.ImitatorConfig` (``Config.imitator``).
- ``humanoid``: optional :class:`posetriplet.humanoid.Humanoid`; default: built from
  ``config.humanoid`` (it must be the one the references were retargeted to).
- ``batch_size == [num_envs]``; all tensors on ``device``; deterministic given ``seed``.

Keys of the tensordicts (``N = num_envs``):

====================  ==============  ===================================================
key                   shape, dtype    meaning
====================  ==============  ===================================================
``observation``       (N, D) float32  proprioception in the heading frame + reference
                                      window (``env.observation_size``)
``action``            (N, A) float32  in [-1, 1]: 29 residual PD targets (x
                                      ``action_scale`` rad around the next reference
                                      pose) + 6 residual root wrench (force, torque in
                                      the heading frame, x ``root_force_scale`` body
                                      weights / body-weight metres)
``reward``            (N, 1) float32  weighted sum of the reward terms, in [0, 1]
``done``              (N, 1) bool     ``terminated | truncated``
``terminated``        (N, 1) bool     fell / deviated / diverged (train mode only)
``truncated``         (N, 1) bool     reference clip ended or episode step limit
``("info", "joints")``   (N, 17, 3) f32  simulated H36M joints, world frame, metres
``("info", "qpos")``     (N, nq) f64     simulator configuration
``("info", "qvel")``     (N, nv) f64     simulator velocity
``("info", "sequence")`` (N,) int64      index of the reference clip (-1 in round 0)
``("info", "frame")``    (N,) int64      reference frame this state corresponds to
``("info", "fail_safe")`` (N,) bool      rollout mode: the state was re-initialised
                                      from the reference this step (one termination
                                      counted for the sequence)
``("info", "diverged")`` (N,) bool       the simulation blew up (NaN, MuJoCo warning,
                                      absurd speed) this step and was reset
``("info", "active")``   (N,) bool       rollout mode: False once the env has no clip
                                      left to play (its data is padding)
``("info", "reward_terms")`` (N, K) f32  each reward term, ``env.reward_term_names``
====================  ==============  ===================================================

Modes:

- ``"train"``: reference state initialisation (random clip, weighted by length, and
  random start frame), early termination (``terminated``) on a fall or deviation.
- ``"rollout"``: clips are played in order ``0 .. S-1`` from frame 0, one per env at a
  time, each to its last frame (``truncated`` then; the next reset takes the next clip).
  A termination never ends the episode: the env is re-initialised from the reference
  state at the current frame (fail-safe), and ``env.terminations[sequence]`` (the
  paper's termination number) is incremented. ``env.finished`` is True once every
  clip has been played; ``env.terminations`` and ``env.diverged`` are numpy arrays.

Attributes: ``observation_size``, ``action_size``, ``humanoid``, ``reward_term_names``,
``terminations`` (per sequence), ``diverged`` (per sequence, simulation blow-ups),
``num_diverged`` (total).
"""
