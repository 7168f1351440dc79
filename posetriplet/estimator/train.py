"""Training the temporal conv estimator on 2D-3D windows.

The loop follows VideoPose3D's recipe on a step budget: Adam (AMSGrad), the learning
rate decayed exponentially (``lr * lr_decay ** (step / decay_every)``), batch-norm
momentum decayed from 0.1 to 0.001 over the run, gradient-norm clipping, and
left/right flip augmentation (each window mirrored with probability ``flip_probability``,
inputs and targets together), and detector-like noise on the labeled windows' 2D
(``input_jitter``, ``input_outlier_rate``; :mod:`.augment`). A warm-started run with
``warm_start_averaging`` returns an exponential moving average of its weights (torch's
``AveragedModel``), which the last iterate's noise does not reach.

Losses (camera frame, metres):

- pose: root-relative joints, VideoPose3D's MPJPE (``pose_loss = "mpjpe"``, the default)
  or the mean squared error (``"mse"``);
- trajectory: :func:`trajectory_loss`, the root's Euclidean error weighted by the inverse
  of its true depth (VideoPose3D's ``weighted_mpjpe`` with ``w = 1 / z``): a 10 cm error
  at 10 m costs as much as 5 cm at 5 m, matching what the image can resolve.

Windows come from any sampler with ``sample(batch_size) -> (slopes (B, RF, 17, 2),
points (B, 17, 3))``: :class:`.data.WindowSampler` (fixed pairs from a store) or
:class:`posetriplet.projector.heuristic.ProjectedWindowSampler` (fresh cameras per window).
Runs are deterministic given the seed (``torch`` on one device, seeded samplers).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from .. import metrics, skeleton
from .data import PERM, flip_keypoints, flip_points
from .augment import InputNoise
from .config import EstimatorConfig, TrainConfig
from .distributed import WindowForward, any_across, init_process_group, local_device, mean_across, wrap
from .model import TemporalModel
from .threads import torch_threads


def pose_loss(predicted: torch.Tensor, target: torch.Tensor, kind: str = "mse") -> torch.Tensor:
    """Loss between root-relative poses ``(..., 17, 3)``."""
    if kind == "mse":
        return ((predicted - target) ** 2).sum(-1).mean()
    if kind == "mpjpe":
        return metrics.mpjpe(predicted, target)
    raise ValueError(f"unknown pose loss {kind!r}; known: mse, mpjpe")


def trajectory_loss(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Root Euclidean error weighted by inverse true depth: ``mean(|p - t| / t_z)``."""
    return (torch.linalg.norm(predicted - target, dim=-1) / target[..., 2].abs().clamp_min(1e-3)).mean()


def reprojection_loss(joints: torch.Tensor, slopes: torch.Tensor, confidence: torch.Tensor) -> torch.Tensor:
    """Confidence-weighted distance between the projection of camera-frame ``joints``
    ``(B, 17, 3)`` and the observed ray slopes ``(B, 17, 2)``, in metres at the subject:
    each joint's slope error is scaled by its root's (detached) depth, so the term is
    commensurate with the pose loss and does not reward pushing the body away."""
    depth = joints[..., 2:].clamp_min(0.1)
    error = torch.linalg.norm(joints[..., :2] / depth - slopes, dim=-1)
    scale = joints[:, :1, 2].detach().clamp_min(0.1)
    return (error * scale * confidence).sum() / confidence.sum().clamp_min(1e-6)


def bones_of(pose: torch.Tensor) -> torch.Tensor:
    """Bone lengths ``(B, 16)`` of poses ``(B, 17, 3)``, in ``skeleton.BONES`` order."""
    parents, children = (list(x) for x in zip(*skeleton.BONES))
    return torch.linalg.norm(pose[:, children] - pose[:, parents], dim=-1)


def bone_length_loss(pose: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
    """Mean absolute difference (metres) between the bone lengths of poses ``(B, 17, 3)`` and
    ``lengths`` ``(16,)``: the body size the 2D cannot tell, taken from the 3D side."""
    return (bones_of(pose) - lengths).abs().mean()


def default_device() -> torch.device:
    """CUDA when present (under torchrun: this rank's GPU), else the CPU."""
    return local_device()


def build_model(config: EstimatorConfig, sampler, seed: int, device=None, stats_windows: int = 4096):
    """A fresh model whose input normalisation is fitted on windows drawn from ``sampler``
    (with a separate generator, so the training draws do not depend on it)."""
    from .data import fit_normalization

    torch.manual_seed(seed)
    model = TemporalModel(config)
    slopes, points = sampler.sample(stats_windows)
    mean, std, depth = fit_normalization(slopes, points[:, 0, 2])
    model.set_normalization(mean, std, depth)
    return model.to(device or default_device())


@dataclass
class TrainResult:
    model: TemporalModel
    history: list[dict]
    """One record per logged step: step, lr, losses; evaluations add P1/P2 (mm)."""
    seconds: float
    steps: int


def train(model: TemporalModel, sampler, config: TrainConfig, evaluate=None, progress: bool = True,
          log_every: int = 50, unlabeled=None, warm_started: bool = False) -> TrainResult:
    """Train ``model`` in place on windows from ``sampler``.

    ``unlabeled`` (optional, a :class:`.data.UnlabeledWindowSampler` of the real 2D) adds
    the self-supervised terms of VideoPose3D's semi-supervised training on real input: the
    reprojection of the prediction onto the observed keypoints (``reprojection_weight``) and
    the bone lengths of the prediction against those of the 3D side
    (``bone_length_weight``); ``unlabeled_batch_size`` real windows join every step, in the
    same forward pass (so batch norm sees both). ``evaluate(model) -> dict`` (optional) is
    called every ``eval_every`` steps and at the end; its numbers go into the history.
    ``warm_started`` (``model`` continues an earlier run) turns on ``warm_start_averaging``
    and trains ``warm_start_steps_factor`` x ``steps`` steps (:meth:`TrainConfig.warm_started`).

    Under ``torchrun`` the run is data-parallel (:mod:`.distributed`): each rank trains on
    its slice of the same global batch, and only rank 0 evaluates and shows progress.
    """
    if warm_started:
        config = config.warm_started()
    with torch_threads(config.num_threads):
        return _train(model, sampler, config, evaluate, progress, log_every, unlabeled, warm_started)


def _train(model, sampler, config: TrainConfig, evaluate, progress: bool, log_every: int,
           unlabeled=None, warm_started: bool = False) -> TrainResult:
    device = next(model.parameters()).device
    ranks = init_process_group()
    labeled_slice = ranks.shard(config.batch_size, "train.batch_size")
    torch.manual_seed(config.seed)
    model.seed_dropout([config.seed, 3, ranks.rank] if ranks.distributed else [config.seed, 3])
    flip_rng = np.random.default_rng(config.seed + 1)
    if config.input_jitter == "fit":
        raise ValueError("train.input_jitter 'fit' must be resolved against the real 2D before training "
                         "(posetriplet.estimator.augment.resolve_input_jitter)")
    noise = InputNoise(config.input_jitter, config.input_outlier_rate, config.input_outlier_size,
                       [config.seed, 5])
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, amsgrad=True)
    forward = wrap(WindowForward(model), ranks)
    if not ranks.is_main:
        evaluate, progress = None, False
    # VideoPose3D decays batch-norm momentum 0.1 -> 0.001 over ~10^5 steps; on a short
    # budget that would leave the running statistics averaging stale early batches, so
    # the final momentum keeps them within the last ~steps/20 batches.
    final_momentum = min(0.1, max(0.001, 20.0 / max(1, config.steps)))
    average = None
    if warm_started and config.warm_start_averaging > 0:
        from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

        # Buffers too: the batch-norm statistics must belong to the averaged weights.
        average = AveragedModel(model, multi_avg_fn=get_ema_multi_avg_fn(config.warm_start_averaging_decay),
                                use_buffers=True)
    result_model = average.module if average is not None else model
    history: list[dict] = []
    start = time.perf_counter()
    step = 0
    bar = tqdm(range(config.steps), desc="train", disable=not progress, mininterval=2.0)
    semi = unlabeled is not None and config.unlabeled_batch_size > 0 and \
        (config.reprojection_weight > 0 or config.bone_length_weight > 0)
    unlabeled_slice = ranks.shard(config.unlabeled_batch_size, "train.unlabeled_batch_size") if semi else None
    critic = None
    if semi and config.novel_view_weight > 0:
        from .novel_view import NovelViewCritic

        critic = NovelViewCritic(device, seed=config.seed + 7, lr=config.novel_view_lr, ranks=ranks,
                                 batch=config.unlabeled_batch_size)
    zero = {"loss": 0.0, "pose": 0.0, "trajectory": 0.0, "reprojection": 0.0, "bone": 0.0, "novel_view": 0.0,
            "critic": 0.0, "n": 0}
    running = dict(zero)
    for step in bar:
        progress_frac = step / max(1, config.steps - 1)
        lr = config.lr * config.lr_decay ** (step / max(1, config.decay_every))
        for group in optimizer.param_groups:
            group["lr"] = lr
        momentum = 0.1 * (final_momentum / 0.1) ** progress_frac
        for bn in (model.expand_bn, *model.temporal_bn, *model.pointwise_bn):
            bn.momentum = momentum

        # Every rank draws the global batch (same seeds) and keeps its slice of it.
        slopes, points = sampler.sample(config.batch_size)
        slopes = noise(slopes)
        flip = flip_rng.random(len(slopes)) < config.flip_probability
        slopes, points, flip = slopes[labeled_slice], points[labeled_slice], flip[labeled_slice]
        if flip.any():
            slopes = slopes.copy()
            points = points.copy()
            slopes[flip] = flip_keypoints(slopes[flip])
            points[flip] = flip_points(points[flip])
        n_labeled = len(slopes)
        if semi:
            real, confidence = unlabeled.sample(config.unlabeled_batch_size)
            mirror = flip_rng.random(len(real)) < config.flip_probability
            real, confidence = real[unlabeled_slice], confidence[unlabeled_slice]
            mirror = mirror[unlabeled_slice]
            if mirror.any():
                real, confidence = real.copy(), confidence.copy()
                real[mirror] = flip_keypoints(real[mirror])
                confidence[mirror] = confidence[mirror][:, PERM]
            slopes = np.concatenate([slopes, real])
            confidence = torch.from_numpy(np.ascontiguousarray(confidence)).to(device)
        slopes = torch.from_numpy(np.ascontiguousarray(slopes)).to(device)
        points = torch.from_numpy(np.ascontiguousarray(points)).to(device)

        model.train()
        pose_all, root_all = forward(slopes)
        pose, root = pose_all[:n_labeled], root_all[:n_labeled]
        target_root = points[:, 0]
        target_pose = points - points[:, :1]
        l_pose = pose_loss(pose, target_pose, config.pose_loss)
        l_traj = trajectory_loss(root, target_root)
        loss = l_pose + config.trajectory_weight * l_traj
        l_reproj = l_bone = torch.zeros((), device=device)
        if semi:
            real_pose, real_root = pose_all[n_labeled:], root_all[n_labeled:]
            centre = slopes[n_labeled:, model.receptive_field // 2]
            l_reproj = reprojection_loss(real_pose + real_root[:, None], centre, confidence)
            lengths = bones_of(target_pose.detach()).mean(0)
            l_bone = bone_length_loss(real_pose, lengths)
            loss = loss + config.reprojection_weight * l_reproj + config.bone_length_weight * l_bone
        l_view = torch.zeros((), device=device)
        if critic is not None:
            l_view = critic.generator_loss(real_pose + real_root[:, None])
            loss = loss + config.novel_view_weight * l_view
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if config.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
        optimizer.step()
        if average is not None:
            average.update_parameters(model)
        if critic is not None:
            running["critic"] += critic.step(centre.detach())

        running["loss"] += float(loss.detach())
        running["pose"] += float(l_pose.detach())
        running["trajectory"] += float(l_traj.detach())
        running["reprojection"] += float(l_reproj.detach())
        running["bone"] += float(l_bone.detach())
        running["novel_view"] += float(l_view.detach())
        running["n"] += 1
        last = step == config.steps - 1
        over_time = config.max_seconds > 0 and time.perf_counter() - start > config.max_seconds
        if config.max_seconds > 0:
            over_time = any_across(over_time, ranks)  # ranks stop together, or the next all-reduce hangs
        if (step + 1) % log_every == 0 or last or over_time:
            n = running.pop("n")
            means = mean_across({k: v / n for k, v in running.items()}, ranks)
            record = {"step": step + 1, "lr": lr, "seconds": time.perf_counter() - start,
                      **{f"loss_{k}" if k != "loss" else k: v for k, v in means.items()}}
            running = dict(zero)
            if evaluate is not None and (last or over_time or (config.eval_every and (step + 1) % config.eval_every == 0)):
                result_model.eval()
                record.update(evaluate(result_model))
            history.append(record)
            bar.set_postfix(loss=f"{record['loss']:.4f}")
        if over_time:
            break
    if average is not None:
        model.load_state_dict(average.module.state_dict())
    model.eval()
    return TrainResult(model, history, time.perf_counter() - start, step + 1)

