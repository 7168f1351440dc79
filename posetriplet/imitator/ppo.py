"""Proximal policy optimisation with TorchRL, for any batched TorchRL environment.

The trainer is environment-agnostic: it takes a factory ``make_env(num_envs, seed) -> EnvBase``
whose observation is one flat float vector under ``"observation"`` and whose action lies in
``[-1, 1]`` under ``"action"`` (the batched imitation task, or any test environment).

Pieces, all TorchRL/TensorDict:

- :class:`ActorCritic`: a Gaussian actor (:class:`~torchrl.modules.ProbabilisticActor` over
  :class:`~torchrl.modules.IndependentNormal`, state-independent learned scale; the environment
  clips actions to ``[-1, 1]``, as in the paper's RFC policy) and a value network
  (:class:`~torchrl.modules.ValueOperator`), sharing one :class:`ObservationNormalizer` whose running
  statistics are buffers: they travel in the state dict, hence in every checkpoint.
- :class:`~torchrl.collectors.Collector` gathers ``num_envs * steps_per_env`` frames per batch;
  :class:`~torchrl.objectives.value.GAE` computes advantages (bootstrapping through truncation, not
  through termination); :class:`~torchrl.objectives.ClipPPOLoss` is optimised with Adam for a few
  epochs of shuffled minibatches.
- The observation statistics are updated *after* the epochs of each batch, so the log-probabilities
  stored at collection time always match the networks the loss evaluates.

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
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import IndependentNormal, ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from ..errors import InputError
from .checkpoint import Checkpoint, load_checkpoint, save_checkpoint
from .ppo_config import (BudgetConfig, CheckpointConfig, CollectorConfig, LossConfig, NetworkConfig,  # noqa: F401
                         OptimConfig, PPOConfig, PretrainConfig)


# --- networks -------------------------------------------------------------------------------

class ObservationNormalizer(nn.Module):
    """Running mean/variance of observations (parallel Welford), as buffers in the state dict."""

    def __init__(self, dim: int, clip: float = 10.0, min_std: float = 1e-2):
        super().__init__()
        self.clip, self.min_std = float(clip), float(min_std)
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("m2", torch.zeros(dim, dtype=torch.float64))

    @property
    def std(self) -> torch.Tensor:
        if self.count < 2:
            return torch.ones_like(self.mean)
        return (self.m2 / (self.count - 1)).sqrt().clamp_min(self.min_std)

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        x = x.reshape(-1, self.mean.shape[0]).to(self.mean)
        x = x[torch.isfinite(x).all(-1)]
        n = x.shape[0]
        if n == 0:
            return
        batch_mean = x.mean(0)
        batch_m2 = ((x - batch_mean) ** 2).sum(0)
        total = self.count + n
        delta = batch_mean - self.mean
        self.mean += delta * (n / total)
        self.m2 += batch_m2 + delta ** 2 * (self.count * n / total)
        self.count.fill_(total)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        mean, std = self.mean.to(x.dtype), self.std.to(x.dtype)
        return ((x - mean) / std).clamp(-self.clip, self.clip)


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
    """The policy (``actor``) and value function (``critic``) on one shared normaliser."""

    def __init__(self, observation_dim: int, action_dim: int, network: NetworkConfig):
        super().__init__()
        self.observation_dim, self.action_dim, self.network_config = observation_dim, action_dim, network
        hidden = list(network.hidden)
        self.normalizer = ObservationNormalizer(observation_dim, clip=network.obs_clip)
        # Small output gain: the initial policy stays near zero action (the reference pose).
        self.actor_net = nn.Sequential(
            self.normalizer, _mlp([observation_dim, *hidden, action_dim], network.activation, 0.01),
            AddStateIndependentNormalScale(action_dim, scale_lb=network.min_std,
                                           init_value=network.init_log_std))
        self.critic_net = nn.Sequential(self.normalizer,
                                        _mlp([observation_dim, *hidden, 1], network.activation, 1.0))
        # A plain Gaussian, not a tanh-squashed one: with a small scale, squashed samples sit at
        # +-1 in float32 and their log-probabilities (through atanh) blow up the PPO ratio
        # (measured: KL ~1 and 80% clipped ratios per batch after cloning a saturating controller).
        self.actor = ProbabilisticActor(
            TensorDictModule(self.actor_net, in_keys=["observation"], out_keys=["loc", "scale"]),
            in_keys=["loc", "scale"], distribution_class=IndependentNormal, return_log_prob=True)
        self.critic = ValueOperator(self.critic_net, in_keys=["observation"])

    def act(self, observation: torch.Tensor, deterministic: bool = True) -> torch.Tensor:
        """Actions in ``[-1, 1]`` for a batch of raw observations (the clipped mean when deterministic)."""
        from tensordict import TensorDict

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


class _Stopwatch:
    """Accumulates the time spent inside a module's forward calls (forward hooks)."""

    def __init__(self, module: nn.Module):
        self.seconds = 0.0
        self._start = 0.0
        module.register_forward_pre_hook(self._pre)
        module.register_forward_hook(self._post)

    def _pre(self, *_):
        self._start = time.perf_counter()

    def _post(self, *_):
        self.seconds += time.perf_counter() - self._start


class _EpisodeTracker:
    """Return and length of the episodes finished in each batch, across batch boundaries."""

    def __init__(self):
        self.returns = None
        self.lengths = None

    def update(self, batch) -> tuple[list[float], list[int]]:
        reward = batch["next", "reward"].reshape(-1, batch.shape[-1]).cpu()
        done = batch["next", "done"].reshape(-1, batch.shape[-1]).cpu()
        if self.returns is None or self.returns.shape[0] != reward.shape[0]:
            self.returns = torch.zeros(reward.shape[0], dtype=torch.float64)
            self.lengths = torch.zeros(reward.shape[0], dtype=torch.long)
        finished_returns, finished_lengths = [], []
        for t in range(reward.shape[1]):
            self.returns += reward[:, t]
            self.lengths += 1
            d = done[:, t]
            if d.any():
                finished_returns += self.returns[d].tolist()
                finished_lengths += self.lengths[d].tolist()
                self.returns[d] = 0
                self.lengths[d] = 0
        return finished_returns, finished_lengths

    @property
    def running_length(self) -> float:
        return float(self.lengths.float().mean()) if self.lengths is not None else 0.0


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
    env = make_env(config.collector.num_envs, seed)
    obs_dim = int(env.observation_spec["observation"].shape[-1])
    action_dim = int(env.action_spec.shape[-1])

    checkpoint = load_checkpoint(init, device) if isinstance(init, (str, Path)) else init
    if checkpoint is not None:
        if (checkpoint.observation_dim, checkpoint.action_dim) != (obs_dim, action_dim):
            raise InputError(checkpoint.path, f"policy was trained for observation/action sizes "
                                              f"{checkpoint.observation_dim}/{checkpoint.action_dim}, "
                                              f"this environment has {obs_dim}/{action_dim}")
        model = checkpoint.model.to(device)
    else:
        model = build_actor_critic(obs_dim, action_dim, config.network).to(device)
    optimizer = _optimizer(model, config.optim)
    if checkpoint is not None and checkpoint.optimizer and config.checkpoint.load_optimizer:
        optimizer.load_state_dict(checkpoint.optimizer)
        for group, lr in zip(optimizer.param_groups, (config.optim.actor_lr, config.optim.critic_lr)):
            group["lr"] = lr
    loss_module, gae = _loss_module(model, config.loss)
    pretrain = None
    if (checkpoint is None or config.pretrain.on_warm_start) and config.pretrain.frames > 0 \
            and controller is not None:
        pretrain = clone_controller(model, env, controller(env), config.pretrain, seed=seed, progress=progress)
    prior_frames = checkpoint.frames if checkpoint is not None else 0
    history: list[dict] = list(checkpoint.history) if checkpoint is not None else []

    frames_per_batch = config.collector.steps_per_env * max(1, env.batch_size.numel())
    batches = max(1, math.ceil(config.budget.total_frames / frames_per_batch))
    collector = Collector(env, model.actor, frames_per_batch=frames_per_batch,
                          total_frames=batches * frames_per_batch, env_device=env.device,
                          policy_device=device, storing_device=device,
                          exploration_type=ExplorationType.RANDOM, auto_register_policy_transforms=False)
    policy_clock = _Stopwatch(model.actor)
    shuffle = torch.Generator().manual_seed(seed + 1)
    episodes = _EpisodeTracker()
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
    last = time.perf_counter()
    try:
        for index, batch in enumerate(collector):
            warmup = index < config.optim.critic_warmup_batches
            optimizer.param_groups[0]["lr"] = 0.0 if warmup else config.optim.actor_lr
            now = time.perf_counter()
            policy_seconds, policy_clock.seconds = policy_clock.seconds, 0.0
            collect_seconds = now - last
            batch = batch.to(device)
            with torch.no_grad():
                gae(batch)
            advantage_seconds = time.perf_counter() - now

            t_update = time.perf_counter()
            flat = batch.reshape(-1)
            sums = {"loss_objective": 0.0, "loss_critic": 0.0, "loss_entropy": 0.0, "entropy": 0.0,
                    "kl_approx": 0.0, "clip_fraction": 0.0}
            steps = 0
            mb = min(config.optim.minibatch_size, flat.shape[0])
            stop = False
            for _ in range(config.optim.epochs):
                if stop:
                    break
                order = torch.randperm(flat.shape[0], generator=shuffle).to(device)
                for start in range(0, flat.shape[0] - mb + 1, mb):
                    out = loss_module(flat[order[start:start + mb]])
                    if (config.optim.target_kl > 0 and not warmup and "kl_approx" in out.keys()
                            and float(out["kl_approx"].mean()) > 1.5 * config.optim.target_kl):
                        stop = True
                        break
                    total = out["loss_objective"] + out["loss_critic"]
                    if "loss_entropy" in out.keys():
                        total = total + out["loss_entropy"]
                    optimizer.zero_grad(set_to_none=True)
                    total.backward()
                    if config.optim.max_grad_norm > 0:
                        nn.utils.clip_grad_norm_(model.parameters(), config.optim.max_grad_norm)
                    optimizer.step()
                    for key in sums:
                        if key in out.keys():
                            sums[key] += float(out[key].detach().mean())
                    steps += 1
            if config.optim.update_normalizer:
                model.normalizer.update(flat["observation"])
            update_seconds = time.perf_counter() - t_update

            frames += flat.shape[0]
            returns, lengths = episodes.update(batch)
            terminated = batch["next", "terminated"].reshape(-1).sum().item()
            record = {
                "batch": len(history), "frames": prior_frames + frames,
                "reward": float(batch["next", "reward"].mean()),
                "episode_return": float(torch.tensor(returns).mean()) if returns else float("nan"),
                "episode_length": float(torch.tensor(lengths, dtype=torch.float).mean()) if lengths else float("nan"),
                "episodes": len(lengths),
                "terminated_share": terminated / len(lengths) if lengths else float("nan"),
                "seconds": {"simulation": collect_seconds - policy_seconds, "policy": policy_seconds,
                            "advantage": advantage_seconds, "update": update_seconds},
                **{k: v / max(1, steps) for k, v in sums.items()},
                "gradient_steps": steps,
            }
            term_names = getattr(env, "reward_term_names", None)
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
            history.append(record)
            if log is not None:
                log(record)
            bar.update(flat.shape[0])
            bar.set_postfix(reward=f"{record['reward']:.3f}",
                            ep_len=f"{record['episode_length']:.0f}" if lengths else f">{episodes.running_length:.0f}",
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
    updated from those observations, then the actor's mean (clipped to [-1, 1]) is regressed onto the clean
    controller action (mean squared error on the clipped mean). Returns a summary (frames, seconds,
    loss before/after).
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
    obs = torch.cat(observations).to(next(model.parameters()).device)
    target = torch.cat(actions).clamp(-1.0, 1.0).to(obs.device)
    model.normalizer.update(obs)
    body = model.actor_net[:2]  # normaliser + MLP: the Gaussian mean
    optimizer = torch.optim.Adam(body.parameters(), lr=config.lr)
    order_rng = torch.Generator().manual_seed(seed + 3)

    def loss_on(index):
        return ((body(obs[index]).clamp(-1.0, 1.0) - target[index]) ** 2).mean()

    with torch.no_grad():
        before = float(loss_on(slice(None)))
    mb = min(config.minibatch_size, len(obs))
    for _ in tqdm(range(config.epochs), desc="clone: fit", disable=not progress, mininterval=1.0):
        order = torch.randperm(len(obs), generator=order_rng).to(obs.device)
        for start in range(0, len(obs) - mb + 1, mb):
            loss = loss_on(order[start:start + mb])
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
    with torch.no_grad():
        after = float(loss_on(slice(None)))
    return {"frames": int(len(obs)), "seconds": time.perf_counter() - started, "loss_before": before,
            "loss_after": after}
