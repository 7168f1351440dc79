"""The ``ppo`` config section: collector, network, loss, optimiser, checkpoint, budget.

Kept apart from :mod:`posetriplet.imitator.ppo` so that loading a config never imports torch.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, field

from ..errors import InputError


#: Collection engines of ``ppo.collector.backend`` (TorchRL ``Collector(backend=...)``).
COLLECTOR_BACKENDS = ("direct", "process", "ray")


@dataclass(frozen=True)
class CollectorConfig:
    """How experience is gathered (``posetriplet.imitator.collectors``; docs/imitator.md,
    "Collector backends")."""

    num_envs: int = 64
    """Simulations stepped together in the batched environment (``direct``; with
    ``envs_per_worker: 0`` also the total over the workers of the other backends)."""
    steps_per_env: int = 64
    """Control steps per environment per batch; a batch holds ``num_envs * steps_per_env`` frames
    (``workers * envs_per_worker * steps_per_env`` for ``process``/``ray``)."""
    backend: str = "direct"
    """Where the environments are stepped: ``direct`` (one batched environment in the trainer's
    process), ``process`` (``workers`` local processes) or ``ray`` (``workers`` Ray actors; needs
    the ``ray`` extra). Every backend collects synchronously: one batch is one policy version."""
    workers: int = 2
    """Collection workers of ``process``/``ray``, each with its own batched environment, seed and
    copy of the policy (ignored by ``direct``)."""
    envs_per_worker: int = 0
    """Simulations per worker (0: ``num_envs / workers``, so the batch is the same as ``direct``'s;
    ``num_envs`` must then be divisible by ``workers``)."""
    threads_per_worker: int = 1
    """MuJoCo threads of each worker's batched environment (``imitator.env.num_threads`` is the
    ``direct`` backend's); one per worker, the workers being the parallelism."""
    ray_address: str | None = None
    """``ray``: the cluster to join (``auto``: the one running on this machine or named by
    ``RAY_ADDRESS``; ``ray://host:10001``: a remote one); ``null``: start a local Ray instance
    (about 10 s) for the run, stopped after it."""
    ray_cpus_per_worker: float = 1.0
    """``ray``: CPUs each worker actor reserves (the cluster must have ``workers`` times this)."""

    @property
    def worker_envs(self) -> int:
        """Simulations per worker of ``process``/``ray``."""
        return self.envs_per_worker or self.num_envs // max(1, self.workers)

    def validate(self, source: str = "config.ppo.collector") -> None:
        """Raise a one-line :class:`~posetriplet.errors.InputError` for a collector that cannot run."""
        if self.backend not in COLLECTOR_BACKENDS:
            raise InputError(f"{source}.backend", f"unknown backend {self.backend!r}; known: "
                                                  f"{', '.join(COLLECTOR_BACKENDS)}")
        if self.num_envs < 1 or self.steps_per_env < 1:
            raise InputError(source, f"num_envs ({self.num_envs}) and steps_per_env ({self.steps_per_env}) "
                                     f"must be at least 1")
        if self.backend == "direct":
            return
        if self.workers < 1:
            raise InputError(f"{source}.workers", f"must be at least 1, got {self.workers}")
        if self.envs_per_worker < 0:
            raise InputError(f"{source}.envs_per_worker", f"must be 0 (num_envs / workers) or more, "
                                                          f"got {self.envs_per_worker}")
        if self.envs_per_worker == 0 and self.num_envs % self.workers:
            raise InputError(f"{source}.num_envs", f"{self.num_envs} environments cannot be split evenly "
                                                   f"over {self.workers} workers; set envs_per_worker")
        if self.threads_per_worker < 1:
            raise InputError(f"{source}.threads_per_worker", f"must be at least 1, got {self.threads_per_worker}")
        if self.ray_cpus_per_worker <= 0:
            raise InputError(f"{source}.ray_cpus_per_worker", f"must be positive, got {self.ray_cpus_per_worker}")
        if self.backend == "ray" and importlib.util.find_spec("ray") is None:
            raise InputError(f"{source}.backend", "'ray' needs Ray: pip install 'posetriplet[ray]'")


@dataclass(frozen=True)
class NetworkConfig:
    """Actor and critic networks (a checkpoint keeps its own copy of this)."""

    hidden: tuple[int, ...] = (256, 256)
    """Hidden layer widths of both the actor and the critic MLP."""
    activation: str = "tanh"
    """Hidden activation: ``tanh``, ``elu`` or ``relu``."""
    init_log_std: float = -1.0
    """Initial log standard deviation of the Gaussian policy (-1: about 0.37 of the action range)."""
    min_std: float = 0.02
    """Lower bound of that standard deviation, so exploration never collapses to zero."""
    obs_clip: float = 10.0
    """Normalised observations are clipped to ``[-obs_clip, obs_clip]`` (outliers, fallen states)."""


@dataclass(frozen=True)
class LossConfig:
    """The clipped PPO objective and GAE."""

    gamma: float = 0.95
    """Discount factor (the paper's imitator: 0.95)."""
    lmbda: float = 0.95
    """GAE lambda."""
    clip_epsilon: float = 0.2
    """PPO ratio clip."""
    entropy_coeff: float = 0.0
    """Weight of the entropy bonus (0: exploration is set by the learned scale alone)."""
    critic_coeff: float = 0.5
    """Weight of the value loss."""
    critic_loss: str = "l2"
    """Value loss: ``l2``, ``l1`` or ``smooth_l1``."""
    normalize_advantage: bool = True
    """Standardise advantages within each minibatch."""
    residual_wrench_coeff: float = 0.0
    """Weight of a loss term on the policy's mean residual root wrench (the mean square of the
    last :data:`~posetriplet.imitator.task.NUM_ROOT_ACTIONS` action dimensions, in action units):
    a direct pull of the wrench the policy adds to its controller's towards zero, beside the
    reward's residual-force term that PPO can only follow through its returns. 0 (the
    default): off."""
    residual_joint_coeff: float = 0.0
    """Weight of a loss term on the policy's mean joint residual (the mean square of the action
    dimensions before the wrench's: the offsets of the PD targets from the reference, in action
    units): a pull of the joints' correction towards the controller's, so that what the policy
    learns on the hard clips does not shift the joints of motion the controller already tracks.
    0 (the default): off."""

    def __post_init__(self):
        for name in ("residual_wrench_coeff", "residual_joint_coeff"):
            if not getattr(self, name) >= 0:
                raise InputError(f"ppo.loss.{name}", f"must be zero or positive, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class OptimConfig:
    """Adam on the PPO loss."""

    actor_lr: float = 3e-4
    """Learning rate of the actor (and its scale)."""
    critic_lr: float = 1e-3
    """Learning rate of the critic."""
    epochs: int = 4
    """Passes over each batch."""
    minibatch_size: int = 1024
    """Frames per gradient step."""
    max_grad_norm: float = 1.0
    """Gradient-norm clip (0 disables it)."""
    update_normalizer: bool = True
    """Keep updating the observation statistics during this run (off: frozen, e.g. for fine-tuning)."""
    target_kl: float = 0.0
    """Stop a batch's epochs early once a minibatch's approximate KL to the collecting policy
    exceeds 1.5 times this (0: never). Guards a cloned or warm-started policy against big steps."""
    critic_warmup_batches: int = 0
    """First batches of a run in which only the critic learns (the actor's learning rate is 0):
    a cloned or warm-started actor is not pushed around by advantages of an untrained critic."""
    weight_averaging: float = 0.0
    """Share of a run's planned batches, the last ones, whose networks (after each batch's
    update) are averaged with equal weights (stochastic weight averaging,
    ``torch.optim.swa_utils.AveragedModel``) into the weights the run returns and saves; the
    observation statistics stay the last ones. The planned batches are the frame budget's; a run
    that its wall-clock budget stops before the averaged ones returns its last weights. 0 (the
    default): the last weights."""

    def __post_init__(self):
        if not 0.0 <= self.weight_averaging < 1.0:
            raise InputError("ppo.optim.weight_averaging", f"must be in [0, 1), got {self.weight_averaging!r}")


@dataclass(frozen=True)
class CheckpointConfig:
    """What is saved, and how often."""

    every_batches: int = 0
    """Also save an intermediate checkpoint every this many batches (0: only at the end)."""
    save_optimizer: bool = True
    """Store the Adam state, so a warm start continues the same optimisation."""
    load_optimizer: bool = True
    """On warm start, restore the Adam state when the checkpoint has one."""


@dataclass(frozen=True)
class BudgetConfig:
    """When training stops (whichever comes first)."""

    total_frames: int = 2_000_000
    """Environment samples to collect in this run (rounded up to whole batches)."""
    max_minutes: float = 0.0
    """Wall-clock cap in minutes (0: none). A time cap makes the result depend on machine speed."""


@dataclass(frozen=True)
class PretrainConfig:
    """Behaviour cloning of a controller before PPO (for a policy trained from scratch, and
    for a warm-started one when ``on_warm_start``).

    A few minutes of PPO on two cores cannot discover balance from a random policy; cloning the
    no-learning controller (PD tracking + root wrench) first starts PPO where that controller is,
    and PPO then improves on it. 0 frames: start from the random policy, as the paper does.
    """

    frames: int = 0
    """Controller frames collected for cloning (0: no cloning)."""
    on_warm_start: bool = False
    """Clone before fine-tuning a warm-started policy too: round 1's policy starts from round
    0's path follower, which has never tracked a full-body reference."""
    action_noise: float = 0.1
    """Std of the noise added to the executed controller action, so the data covers the states
    the policy will drift into (the clean action stays the label)."""
    epochs: int = 20
    """Passes over the cloning data."""
    minibatch_size: int = 512
    """Frames per gradient step."""
    lr: float = 1e-3
    """Adam learning rate of the cloning regression."""


@dataclass(frozen=True)
class PPOConfig:
    """PPO training of the imitation policy."""

    collector: CollectorConfig = field(default_factory=CollectorConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)
    budget: BudgetConfig = field(default_factory=BudgetConfig)
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)
    torch_threads: int = 1
    """Threads torch may use while training (0: torch's default). One is fastest on a small
    shared CPU: the simulator steps on its own thread pool, and torch's threads spin-wait
    against it (measured 40x slower per policy call with 2 threads on a loaded 2-core machine)."""
    update_threads: int = 0
    """Threads torch may use for the advantage and the gradient steps, when no simulator runs
    meanwhile (the ``direct`` collector backend; 0: ``torch_threads``); collection goes back to
    ``torch_threads``. 2 made PPO 1.22-1.24x faster on an idle 2-core machine and the update 26x
    slower beside another busy process (docs/imitator.md, "PPO throughput"): for idle machines."""


@dataclass(frozen=True)
class ImitateConfig:
    """The ``imitate`` stage around the trainer: rollouts and what is kept."""

    rollout_envs: int = 32
    """Simulations stepped together in the deterministic rollout of the references."""
    keep_clean_only: bool = False
    """Keep only sequences rolled out with zero terminations (for re-imitating hallucinated motion)."""
    reimitate_frames: int | None = None
    """PPO frames of a re-imitation (``keep_clean_only``) run instead of ``ppo.budget.total_frames``
    (``None``: the same budget): the warm policy only adapts to the hallucinated motion."""
    round0_sequences: int = 64
    """Round 0: random root paths rolled out into the store."""
    round0_min_frames: int = 30
    """Round 0: shorter sequences (after trimming a fall) are dropped."""
    round0_fall_trim: int = 15
    """Round 0: frames cut before a fall (the falling itself is not motion to learn from)."""
