"""Proximal policy optimisation with TorchRL, for any batched TorchRL environment.

The trainer is environment-agnostic: it takes a factory ``make_env(num_envs, seed) -> EnvBase``
whose observation is one flat float vector under ``"observation"`` and whose action lies in
``[-1, 1]`` under ``"action"`` (the batched imitation task, or any test environment).

Pieces, all TorchRL/TensorDict:

- :class:`ActorCritic`: a Gaussian actor (:class:`~torchrl.modules.ProbabilisticActor` over
  :class:`~torchrl.modules.IndependentNormal`, state-independent learned scale; the environment
  clips actions to ``[-1, 1]``, as in the paper's RFC policy) and a value network
  (:class:`~torchrl.modules.ValueOperator`), both behind one :class:`~torchrl.envs.ObservationNorm`
  (``observation_norm``: ``(x - loc) / scale``, written under ``"observation_normalized"``) whose
  ``loc``/``scale`` come from :class:`~torchrl.modules.RunningValueNorm` (``normalizer``: exact
  running mean and variance, Welford). Both are buffers: they travel in the state dict, hence in
  every checkpoint, and a warm start continues the statistics.
- The training environment is ``make_env``'s in a :class:`~torchrl.envs.TransformedEnv` with
  :class:`~torchrl.envs.RewardSum` and :class:`~torchrl.envs.StepCounter` (each finished
  episode's return and length, across batch boundaries).
- :class:`~torchrl.collectors.Collector` gathers ``num_envs * steps_per_env`` frames per batch
  (in this process, or in worker processes or Ray actors: ``ppo.collector.backend``,
  :mod:`posetriplet.imitator.collectors`);
  :class:`~torchrl.objectives.value.GAE` computes advantages (bootstrapping through truncation, not
  through termination); :class:`~torchrl.objectives.ClipPPOLoss` is optimised with Adam for a few
  epochs of minibatches drawn from a :class:`~torchrl.data.ReplayBuffer`
  (:class:`~torchrl.data.LazyTensorStorage`, :class:`~torchrl.data.SamplerWithoutReplacement`,
  a seeded generator); ``torchrl._utils.timeit`` accounts for the time.
- The observation statistics are updated *after* the epochs of each batch, so the log-probabilities
  stored at collection time always match the networks the loss evaluates. (TorchRL's ``VecNorm``
  transform, which updates them on every environment step instead, was measured first: 12% of
  the collection time on the demo clips, most of it at the partial resets, where it also counts
  the environments that did not reset a second time.)

Warm start (:func:`train_ppo` ``init=``) loads a checkpoint's weights, statistics and (optionally)
optimizer state; the sample budget (:class:`BudgetConfig`) counts only the frames of this run.
Progress shows mean reward, episode length and frames/s; every batch records where the time went
(simulation, policy, advantage, update).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import torch
from tensordict import TensorDict
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule, TensorDictSequential
from torch import nn
from torch.optim.swa_utils import AveragedModel
from torchrl._utils import timeit
from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement
from torchrl.envs import Compose, EnvBase, ObservationNorm, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import IndependentNormal, ProbabilisticActor, RunningValueNorm, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from ..errors import InputError
from .checkpoint import Checkpoint, load_checkpoint, save_checkpoint
from .collectors import flatten_workers, make_collector
from .ppo_config import (BudgetConfig, CheckpointConfig, CollectorConfig, LossConfig, NetworkConfig,  # noqa: F401
                         OptimConfig, PPOConfig, PretrainConfig)
from .task import NUM_ROOT_ACTIONS

#: Where the networks' observation normaliser writes the normalised observation.
NORMALIZED = "observation_normalized"
#: Smallest standard deviation a feature is divided by (constant features stay finite).
MIN_STD = 1e-2


def training_env(env: EnvBase) -> TransformedEnv:
    """``env`` with each episode's return (``episode_reward``) and length (``step_count``)."""
    return TransformedEnv(env, Compose(RewardSum(), StepCounter()))


# --- networks -------------------------------------------------------------------------------

_ACTIVATIONS = {"tanh": nn.Tanh, "elu": nn.ELU, "relu": nn.ReLU}


def _mlp(sizes: list[int], activation: str, out_gain: float) -> nn.Sequential:
    if activation not in _ACTIVATIONS:
        raise InputError("config.ppo.network.activation",
                         f"unknown activation {activation!r}; known: {', '.join(_ACTIVATIONS)}")
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        linear = nn.Linear(a, b)
        last = i == len(sizes) - 2
        nn.init.orthogonal_(linear.weight, out_gain if last else math.sqrt(2))
        nn.init.zeros_(linear.bias)
        layers.append(linear)
        if not last:
            layers.append(_ACTIVATIONS[activation]())
    return nn.Sequential(*layers)


class ActorCritic(nn.Module):
    """The policy (``actor``) and value function (``critic``) on one observation normaliser.

    Attributes:
        normalizer: :class:`~torchrl.modules.RunningValueNorm` over observations (``mean``,
            ``m2``, ``count``: every observation it was updated with).
        observation_norm: the :class:`~torchrl.envs.ObservationNorm` both networks start with,
            set from ``normalizer`` by :meth:`update_normalization`.
    """

    def __init__(self, observation_dim: int, action_dim: int, network: NetworkConfig):
        super().__init__()
        self.observation_dim, self.action_dim, self.network_config = observation_dim, action_dim, network
        hidden = list(network.hidden)
        self.normalizer = RunningValueNorm(shape=observation_dim, epsilon=MIN_STD ** 2)
        # Identity until there are statistics.
        self.observation_norm = ObservationNorm(loc=torch.zeros(observation_dim), scale=torch.ones(observation_dim),
                                                in_keys=["observation"], out_keys=[NORMALIZED], standard_normal=True)
        # Normalised observations are clipped first (Hardtanh): outliers (fallen or diverging
        # states) would otherwise saturate every unit. Small output gain: the initial policy
        # stays near zero action (the reference pose). The layout (clip, MLP, scale) keeps the
        # weights' keys of version-1 checkpoints.
        clip = network.obs_clip
        self.actor_net = nn.Sequential(
            nn.Hardtanh(-clip, clip), _mlp([observation_dim, *hidden, action_dim], network.activation, 0.01),
            AddStateIndependentNormalScale(action_dim, scale_lb=network.min_std,
                                           init_value=network.init_log_std))
        self.critic_net = nn.Sequential(nn.Hardtanh(-clip, clip),
                                        _mlp([observation_dim, *hidden, 1], network.activation, 1.0))
        # A plain Gaussian, not a tanh-squashed one: with a small scale, squashed samples sit at
        # +-1 in float32 and their log-probabilities (through atanh) blow up the PPO ratio
        # (measured: KL ~1 and 80% clipped ratios per batch after cloning a saturating controller).
        self.actor = ProbabilisticActor(
            TensorDictSequential(self.observation_norm,
                                 TensorDictModule(self.actor_net, in_keys=[NORMALIZED], out_keys=["loc", "scale"])),
            in_keys=["loc", "scale"], distribution_class=IndependentNormal, return_log_prob=True)
        self.critic = TensorDictSequential(self.observation_norm, ValueOperator(self.critic_net, in_keys=[NORMALIZED]))

    @property
    def observations_seen(self) -> int:
        """How many observations the running statistics have taken in."""
        return int(self.normalizer.count)

    @torch.no_grad()
    def update_normalization(self, observations: torch.Tensor) -> None:
        """Add ``observations`` (``(..., D)``; rows with a non-finite value are skipped) to the
        running statistics and set the normaliser from them."""
        x = observations.reshape(-1, self.observation_dim).to(self.normalizer.mean)
        x = x[torch.isfinite(x).all(-1)]
        if len(x):
            self.normalizer.update(x)
        if self.normalizer.count >= 2:
            self.observation_norm.loc.copy_(self.normalizer.mean)
            self.observation_norm.scale.copy_(self.normalizer.scale())

    def normalize(self, observation: torch.Tensor) -> torch.Tensor:
        """Raw observations as the networks see them (before the clip)."""
        td = TensorDict(observation=observation, batch_size=observation.shape[:-1])
        return self.observation_norm(td)[NORMALIZED]

    def act(self, observation: torch.Tensor, deterministic: bool = True) -> torch.Tensor:
        """Actions in ``[-1, 1]`` for a batch of raw observations (the clipped mean when deterministic)."""
        td = TensorDict(observation=observation, batch_size=observation.shape[:-1])
        kind = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
        with torch.no_grad(), set_exploration_type(kind):
            return self.actor(td)["action"].clamp(-1.0, 1.0)


def build_actor_critic(observation_dim: int, action_dim: int, network: NetworkConfig) -> ActorCritic:
    return ActorCritic(int(observation_dim), int(action_dim), network)


# --- training -------------------------------------------------------------------------------

def resolve_device(device: str | torch.device | None = None) -> torch.device:
    """``device`` if given, else CUDA when available, else CPU."""
    if device is not None:
        return torch.device(device)
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


@dataclass
class PPOResult:
    """What :func:`train_ppo` returns."""

    model: ActorCritic
    optimizer: torch.optim.Optimizer
    frames: int
    """Frames collected in this run."""
    total_frames: int
    """Frames trained on across this run and the warm-start chain."""
    history: list[dict]
    """One record per batch (see :func:`train_ppo`)."""
    timing: dict
    """Seconds spent in simulation, policy, advantage and update over the run, and frames/s."""
    stopped_by: str
    """``"frames"`` or ``"time"``."""
    pretrain: dict | None = None
    """What behaviour cloning did (see :func:`clone_controller`), or ``None``."""


#: ``timeit`` names of the parts of a PPO iteration (the collection's is the wall time between
#: iterations; the policy's, the actor's forward calls inside it).
_TIMERS = {"policy": "ppo/policy", "advantage": "ppo/advantage", "update": "ppo/update"}


def _timer_totals() -> dict:
    """Seconds accumulated so far by each of :data:`_TIMERS` (``timeit``'s registry is global)."""
    totals = timeit.todict(percall=False)
    return {part: totals.get(name, 0.0) for part, name in _TIMERS.items()}


def _time_forward_calls(module: nn.Module, name: str) -> list:
    """Account ``module``'s forward calls to the ``timeit`` timer ``name``; returns the hook
    handles (remove them when done: a warm-started model is the same module again)."""
    return [module.register_forward_pre_hook(lambda *_: timeit.mark_start(name)),
            module.register_forward_hook(lambda *_: timeit.mark_end(name))]


def _minibatches(size: int, batch_size: int, seed: int, device=None) -> ReplayBuffer:
    """A buffer for one batch of ``size`` frames whose samples are seeded permutations of it,
    cut into whole minibatches (each pass over it is a fresh permutation)."""
    return ReplayBuffer(storage=LazyTensorStorage(size, device=device or "cpu"),
                        sampler=SamplerWithoutReplacement(drop_last=True), batch_size=batch_size,
                        generator=torch.Generator().manual_seed(seed))


def _finished_episodes(batch) -> tuple[list[float], list[int], float]:
    """Return and length of the episodes that ended in ``batch`` (``RewardSum`` and
    ``StepCounter`` carry them across batch boundaries), and the mean length so far of those
    still running at its end."""
    nxt = batch["next"]
    done = nxt["done"].reshape(-1)
    returns = nxt["episode_reward"].reshape(-1)[done].double().tolist()
    lengths = nxt["step_count"].reshape(-1)[done].tolist()
    running = float(nxt["step_count"][..., -1, :].float().mean()) if batch.ndim > 1 else float("nan")
    return returns, lengths, running


def wrench_penalty_of(loc: torch.Tensor) -> torch.Tensor:
    """Mean square of a mean action ``loc`` over its residual-wrench dimensions (action units,
    before the environment's clip): ``ppo.loss.residual_wrench_coeff``'s term."""
    return loc[..., -NUM_ROOT_ACTIONS:].pow(2).mean()


def joint_penalty_of(loc: torch.Tensor) -> torch.Tensor:
    """Mean square of a mean action ``loc`` over its joint dimensions (those before the
    residual wrench's; action units, before the environment's clip):
    ``ppo.loss.residual_joint_coeff``'s term; zero for an action of the wrench alone."""
    joints = loc[..., :max(loc.shape[-1] - NUM_ROOT_ACTIONS, 0)]
    return joints.pow(2).mean() if joints.shape[-1] else loc.sum() * 0.0


def residual_wrench_penalty(model: ActorCritic, observation: torch.Tensor) -> torch.Tensor:
    """:func:`wrench_penalty_of` the policy's mean action for raw ``observation``."""
    return wrench_penalty_of(_mean_action(model, observation))


def residual_joint_penalty(model: ActorCritic, observation: torch.Tensor) -> torch.Tensor:
    """:func:`joint_penalty_of` the policy's mean action for raw ``observation``."""
    return joint_penalty_of(_mean_action(model, observation))


def _mean_action(model: ActorCritic, observation: torch.Tensor) -> torch.Tensor:
    loc, _ = model.actor_net(model.normalize(observation))
    return loc


class _ActorMeans:
    """The policy means the PPO loss's own actor forward computes (a forward hook on
    ``actor_net``), so the wrench and joint terms need no second forward pass of the actor."""

    def __init__(self, model: ActorCritic):
        self.means: list[torch.Tensor] = []
        self._handle = model.actor_net.register_forward_hook(lambda _m, _i, out: self.means.append(out[0]))

    def take(self) -> torch.Tensor | None:
        """The one mean computed since the last call (``None`` unless exactly one was)."""
        means, self.means = self.means, []
        return means[0] if len(means) == 1 else None

    def remove(self) -> None:
        self._handle.remove()


#: The keys of a batch the PPO loss reads once GAE has run (the advantage and value target in
#: hand, it needs no ``"next"`` entry).
_LOSS_KEYS = ("observation", "action", "action_log_prob", "advantage", "value_target")


def _loss_module(model: ActorCritic, loss: LossConfig) -> tuple[ClipPPOLoss, GAE]:
    gae = GAE(gamma=loss.gamma, lmbda=loss.lmbda, value_network=model.critic, average_gae=False)
    ppo = ClipPPOLoss(model.actor, model.critic, clip_epsilon=loss.clip_epsilon,
                      entropy_bonus=loss.entropy_coeff > 0, entropy_coeff=loss.entropy_coeff or None,
                      critic_coeff=loss.critic_coeff, loss_critic_type=loss.critic_loss,
                      normalize_advantage=loss.normalize_advantage)
    return ppo, gae


def _optimizer(model: ActorCritic, optim: OptimConfig) -> torch.optim.Adam:
    actor_params = list(model.actor_net[1:].parameters())
    critic_params = list(model.critic_net[1].parameters())
    return torch.optim.Adam([{"params": actor_params, "lr": optim.actor_lr, "name": "actor"},
                             {"params": critic_params, "lr": optim.critic_lr, "name": "critic"}])


def train_ppo(make_env: Callable[[int, int], EnvBase], config: PPOConfig, *, seed: int = 0,
              device: str | torch.device | None = None, init: str | Path | Checkpoint | None = None,
              checkpoint_path: str | Path | None = None, run_config: dict | None = None,
              progress: bool = True, log: Callable[[dict], None] | None = None,
              controller: Callable[[EnvBase], Callable] | None = None) -> PPOResult:
    """Train (or, with ``init``, fine-tune) a policy on ``make_env(num_envs, seed)``.

    Args:
        make_env: builds the batched training environment.
        config: the PPO section of the resolved config.
        seed: seeds torch, the environment and the minibatch shuffling.
        device: where the networks live (default: CUDA if available, else CPU).
        init: a checkpoint (path or loaded) to warm-start from: weights, observation statistics
            and, with ``config.checkpoint.load_optimizer``, the Adam state. Its network shape wins
            over ``config.network``.
        checkpoint_path: where the final (and periodic) checkpoint is written, atomically.
        run_config: the whole resolved run config, stored in the checkpoint.
        progress: show a tqdm bar.
        log: called with each batch record.
        controller: ``controller(env)`` builds a policy (tensordict in, action or tensordict with
            ``"action"`` out) to clone before PPO when ``config.pretrain.frames > 0`` and there is
            no ``init`` (see :class:`PretrainConfig`).

    Each history record holds ``batch``, ``frames``, ``reward`` (mean per step),
    ``episode_return``/``episode_length`` (means over episodes finished in the batch; NaN if
    none), ``terminated_share`` (finished episodes that ended by termination), ``fps``,
    ``seconds`` per part, and the mean loss terms.
    """
    device = resolve_device(device)
    threads_before = torch.get_num_threads()
    if config.torch_threads > 0:
        torch.set_num_threads(config.torch_threads)
    try:
        return _train(make_env, config, seed, device, init, checkpoint_path, run_config, progress, log,
                      controller)
    finally:
        torch.set_num_threads(threads_before)


def _train(make_env, config, seed, device, init, checkpoint_path, run_config, progress, log,
           controller) -> PPOResult:
    from tqdm.auto import tqdm

    started = time.perf_counter()
    deadline = started + 60 * config.budget.max_minutes if config.budget.max_minutes > 0 else None
    torch.manual_seed(seed)
    config.collector.validate()
    base_env = make_env(config.collector.num_envs, seed)
    obs_dim = int(base_env.observation_spec["observation"].shape[-1])
    action_dim = int(base_env.action_spec.shape[-1])

    checkpoint = load_checkpoint(init, device) if isinstance(init, (str, Path)) else init
    if checkpoint is not None:
        if (checkpoint.observation_dim, checkpoint.action_dim) != (obs_dim, action_dim):
            raise InputError(checkpoint.path, f"policy was trained for observation/action sizes "
                                              f"{checkpoint.observation_dim}/{checkpoint.action_dim}, "
                                              f"this environment has {obs_dim}/{action_dim}")
        model = checkpoint.model.to(device)
    else:
        model = build_actor_critic(obs_dim, action_dim, config.network).to(device)
    env = training_env(base_env)
    optimizer = _optimizer(model, config.optim)
    if checkpoint is not None and checkpoint.optimizer and config.checkpoint.load_optimizer:
        optimizer.load_state_dict(checkpoint.optimizer)
        for group, lr in zip(optimizer.param_groups, (config.optim.actor_lr, config.optim.critic_lr)):
            group["lr"] = lr
    loss_module, gae = _loss_module(model, config.loss)
    pretrain = None
    # An environment that adds the controller itself (``env.base_controller``) starts PPO at
    # the controller with a zero action: cloning it would count its action twice.
    adds_controller = getattr(base_env, "controller", None) is not None
    if (checkpoint is None or config.pretrain.on_warm_start) and config.pretrain.frames > 0 \
            and controller is not None and not adds_controller:
        pretrain = clone_controller(model, env, controller(env), config.pretrain, seed=seed, progress=progress)
    prior_frames = checkpoint.frames if checkpoint is not None else 0
    history: list[dict] = list(checkpoint.history) if checkpoint is not None else []

    remote = config.collector.backend != "direct"
    envs = config.collector.workers * config.collector.worker_envs if remote else max(1, env.batch_size.numel())
    frames_per_batch = config.collector.steps_per_env * envs
    batches = max(1, math.ceil(config.budget.total_frames / frames_per_batch))
    # Built before the timing hooks are added: the process and Ray backends pickle the policy.
    collector = make_collector(make_env, env, model.actor, config.collector, seed=seed,
                               frames_per_batch=frames_per_batch, total_frames=batches * frames_per_batch,
                               device=device, exploration_type=ExplorationType.RANDOM)
    if remote:
        collector.update_policy_weights_()  # the workers start from the trainer's weights
    hooks = _time_forward_calls(model.actor, _TIMERS["policy"])
    mb = min(config.optim.minibatch_size, frames_per_batch)
    minibatches = _minibatches(frames_per_batch, mb, seed + 1, device)
    per_epoch = frames_per_batch // mb
    totals = {"simulation": 0.0, "policy": 0.0, "advantage": 0.0, "update": 0.0}
    stopped_by, frames = "frames", 0

    def save(final: bool):
        if checkpoint_path is not None:
            save_checkpoint(checkpoint_path, model, ppo_config=config, config=run_config,
                            optimizer=optimizer if config.checkpoint.save_optimizer else None,
                            frames=prior_frames + frames, history=history,
                            extra={"final": final, "seed": seed})

    bar = tqdm(total=batches * frames_per_batch, unit="frame", disable=not progress, desc="ppo",
               dynamic_ncols=True, mininterval=1.0)
    last, clock = time.perf_counter(), _timer_totals()
    # Only the in-process collector is idle during the update (remote workers may be stepping).
    collection_threads = torch.get_num_threads()
    update_threads = config.update_threads if config.update_threads > 0 and not remote else 0
    actor_means = None
    # Stochastic weight averaging over the last batches of the planned run (equal weights).
    average_from = batches - int(round(config.optim.weight_averaging * batches)) if config.optim.weight_averaging > 0 \
        else None
    averaged = None
    try:
        for index, batch in enumerate(collector):
            collect_seconds = time.perf_counter() - last
            warmup = index < config.optim.critic_warmup_batches
            optimizer.param_groups[0]["lr"] = 0.0 if warmup else config.optim.actor_lr
            batch = flatten_workers(batch).to(device)
            if update_threads:
                torch.set_num_threads(update_threads)
            with timeit(_TIMERS["advantage"]), torch.no_grad():
                gae(batch)

            flat = batch.reshape(-1)
            sums = {"loss_objective": 0.0, "loss_critic": 0.0, "loss_entropy": 0.0, "entropy": 0.0,
                    "kl_approx": 0.0, "clip_fraction": 0.0}
            residual_terms = {name: (coeff, penalty) for name, coeff, penalty in (
                ("loss_residual_wrench", config.loss.residual_wrench_coeff, wrench_penalty_of),
                ("loss_residual_joint", config.loss.residual_joint_coeff, joint_penalty_of)) if coeff > 0}
            sums.update({name: 0.0 for name in residual_terms})
            steps = 0
            with timeit(_TIMERS["update"]):
                actor_means = _ActorMeans(model) if residual_terms else None
                minibatches.empty()
                # Only what the loss reads: copying the whole batch (next observations, info)
                # into the buffer and every minibatch took 4x the time of these five keys.
                minibatches.extend(flat.select(*_LOSS_KEYS))
                stop = False
                for _ in range(config.optim.epochs * per_epoch):
                    minibatch = minibatches.sample()
                    if actor_means is not None:
                        actor_means.take()
                    out = loss_module(minibatch)
                    if (config.optim.target_kl > 0 and not warmup and "kl_approx" in out.keys()
                            and float(out["kl_approx"].mean()) > 1.5 * config.optim.target_kl):
                        stop = True  # the KL guard ends this batch's epochs
                    if stop:
                        break
                    total = out["loss_objective"] + out["loss_critic"]
                    if "loss_entropy" in out.keys():
                        total = total + out["loss_entropy"]
                    if actor_means is not None:
                        loc = actor_means.take()
                        if loc is None:  # fallback: the loss ran the actor other than once
                            loc = _mean_action(model, minibatch["observation"])
                        for name, (coeff, penalty) in residual_terms.items():
                            out[name] = coeff * penalty(loc)
                            total = total + out[name]
                    optimizer.zero_grad(set_to_none=True)
                    total.backward()
                    if config.optim.max_grad_norm > 0:
                        nn.utils.clip_grad_norm_(model.parameters(), config.optim.max_grad_norm)
                    optimizer.step()
                    for key in sums:
                        if key in out.keys():
                            sums[key] += float(out[key].detach().mean())
                    steps += 1
                if actor_means is not None:
                    actor_means.remove()
                if config.optim.update_normalizer:
                    model.update_normalization(flat["observation"])
                if remote:  # weights and normaliser statistics (buffers of the actor) to the workers
                    collector.update_policy_weights_()
            if update_threads:
                torch.set_num_threads(collection_threads)
            now = _timer_totals()
            spent = {k: now[k] - clock[k] for k in now}
            clock = now

            frames += flat.shape[0]
            returns, lengths, running_length = _finished_episodes(batch)
            terminated = batch["next", "terminated"].reshape(-1).sum().item()
            record = {
                "batch": len(history), "frames": prior_frames + frames,
                "reward": float(batch["next", "reward"].mean()),
                "episode_return": float(torch.tensor(returns).mean()) if returns else float("nan"),
                "episode_length": float(torch.tensor(lengths, dtype=torch.float).mean()) if lengths else float("nan"),
                "episodes": len(lengths),
                "terminated_share": terminated / len(lengths) if lengths else float("nan"),
                "seconds": {"simulation": collect_seconds - spent["policy"], "policy": spent["policy"],
                            "advantage": spent["advantage"], "update": spent["update"]},
                **{k: v / max(1, steps) for k, v in sums.items()},
                "gradient_steps": steps,
            }
            term_names = getattr(base_env, "reward_term_names", None)
            if term_names is not None and ("next", "info", "reward_terms") in batch.keys(True):
                means = batch["next", "info", "reward_terms"].reshape(-1, len(term_names)).mean(0).tolist()
                record["reward_terms"] = dict(zip(term_names, means))
            wall = sum(record["seconds"].values())
            record["fps"] = flat.shape[0] / wall if wall > 0 else float("nan")
            for k, v in record["seconds"].items():
                totals[k] += v
            for name, value in record.items():
                if isinstance(value, float) and name not in ("episode_return", "episode_length",
                                                             "terminated_share") and not math.isfinite(value):
                    raise FloatingPointError(f"PPO diverged: {name} is {value} at batch {index}")
            if average_from is not None and index >= average_from:
                averaged = averaged or AveragedModel(model, use_buffers=False)
                averaged.update_parameters(model)
                record["averaged_batches"] = int(averaged.n_averaged)
            history.append(record)
            if log is not None:
                log(record)
            bar.update(flat.shape[0])
            bar.set_postfix(reward=f"{record['reward']:.3f}",
                            ep_len=f"{record['episode_length']:.0f}" if lengths else f">{running_length:.0f}",
                            fps=f"{record['fps']:.0f}", refresh=False)
            if config.checkpoint.every_batches and (index + 1) % config.checkpoint.every_batches == 0:
                save(final=False)
            last = time.perf_counter()
            if deadline is not None and last >= deadline and frames < batches * frames_per_batch:
                stopped_by = "time"
                break
    finally:
        bar.close()
        collector.shutdown()
        for hook in hooks:
            hook.remove()
        if actor_means is not None:  # an update that raised
            actor_means.remove()
    if averaged is not None:  # the averaged networks, the last observation statistics
        with torch.no_grad():
            for live, mean in zip(model.parameters(), averaged.module.parameters()):
                live.copy_(mean)
    elapsed = time.perf_counter() - started
    ppo_seconds = sum(totals.values())
    timing = dict(totals, total=elapsed, frames=frames,
                  frames_per_second=frames / ppo_seconds if ppo_seconds else 0.0,
                  pretrain=pretrain["seconds"] if pretrain else 0.0)
    save(final=True)
    return PPOResult(model=model, optimizer=optimizer, frames=frames, total_frames=prior_frames + frames,
                     history=history, timing=timing, stopped_by=stopped_by, pretrain=pretrain)


def clone_controller(model: ActorCritic, env: EnvBase, controller: Callable, config, *, seed: int = 0,
                     progress: bool = True) -> dict:
    """Behaviour cloning: fit the actor's deterministic action to ``controller`` on its own states.

    The controller drives ``env`` (with Gaussian noise on the executed action, so the data also
    covers slightly perturbed states) for ``config.frames`` frames; the observation statistics are
    updated from those observations, then the actor's mean (clipped to [-1, 1]) is regressed onto
    the clean controller action (mean squared error on the clipped mean). Returns a summary
    (frames, seconds, loss before/after).
    """
    from tqdm.auto import tqdm

    started = time.perf_counter()
    noise = torch.Generator().manual_seed(seed + 2)
    observations, actions = [], []
    td = env.reset()
    collected = 0
    bar = tqdm(total=config.frames, unit="frame", desc="clone: collect", disable=not progress, mininterval=1.0)
    with torch.no_grad():
        while collected < config.frames:
            out = controller(td)
            action = (out if isinstance(out, torch.Tensor) else out["action"]).detach().clone().float()
            observations.append(td["observation"].detach().clone().cpu())
            actions.append(action.cpu())
            executed = action + config.action_noise * torch.randn(action.shape, generator=noise)
            td["action"] = executed.clamp(-1.0, 1.0).to(action.device)
            _, td = env.step_and_maybe_reset(td)
            collected += action.shape[0]
            bar.update(action.shape[0])
    bar.close()
    device = next(model.parameters()).device
    raw = torch.cat(observations).to(device)
    model.update_normalization(raw)
    with torch.no_grad():
        obs = model.normalize(raw)
    data = TensorDict(observation=obs, target=torch.cat(actions).clamp(-1.0, 1.0).to(device),
                      batch_size=[len(obs)])
    body = model.actor_net[:2]  # clip + MLP: the Gaussian mean
    optimizer = torch.optim.Adam(body.parameters(), lr=config.lr)

    def loss_on(td):
        return ((body(td["observation"]).clamp(-1.0, 1.0) - td["target"]) ** 2).mean()

    with torch.no_grad():
        before = float(loss_on(data))
    mb = min(config.minibatch_size, len(data))
    minibatches = _minibatches(len(data), mb, seed + 3, device)
    minibatches.extend(data)
    for _ in tqdm(range(config.epochs), desc="clone: fit", disable=not progress, mininterval=1.0):
        for _ in range(len(data) // mb):
            loss = loss_on(minibatches.sample())
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
    with torch.no_grad():
        after = float(loss_on(data))
    return {"frames": int(len(data)), "seconds": time.perf_counter() - started, "loss_before": before,
            "loss_after": after}
