"""Hallucination: new sequences in-betweened from key frames of different clips.

Every sequence starts from ``context`` consecutive frames of a random clip, turned to a
random heading and moved to the origin. Then, until it is ``sequence_frames`` long, it
gets a new key frame every ``key_interval`` frames, and the model fills the frames between
(with noise, so no two fills are alike):

- the key frame is a random frame of a clip whose source differs from the previous key
  frame's (the mixing that makes new motion);
- it is placed where the data says a body gets to: a root displacement and heading change
  drawn from the data's own over ``key_interval`` frames (:class:`.data.DisplacementPool`,
  in the heading frame of the current last frame; scaled up from the longest span there is
  when every clip is shorter), plus a uniform yaw jitter and Gaussian offset jitter;
- its height is its own (so feet on the ground stay on the ground); generated frames that
  dip below the ground are lifted onto it (``lift_to_ground``).

All sequences advance together, one batched model call per key frame. The output records
where every known frame came from (``attrs["key_frames"]``: per sequence, ``[frame,
source, sequence, source_frame]`` rows; frame field ``key_frame`` = 1 on them).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from .. import skeleton
from ..errors import InputError
from ..store import MotionSet
from . import geometry
from .config import HallucinatorConfig
from .data import Clip, DisplacementPool
from .inference import inbetween, pad_context


def _place(pose: np.ndarray, heading: float, root_xy: np.ndarray) -> np.ndarray:
    """``pose (17, 3)`` turned about its root to face ``heading`` and moved to ``root_xy``."""
    p = torch.from_numpy(np.asarray(pose, dtype=np.float64))[None]
    origin, rotation = geometry.heading_frame(p)
    local = geometry.to_local(p, origin, rotation)
    target_rotation = geometry.yaw_matrix(torch.tensor([heading], dtype=torch.float64))
    target_origin = torch.tensor([[root_xy[0], root_xy[1], 0.0]], dtype=torch.float64)
    return geometry.to_world(local, target_origin, target_rotation)[0].numpy()


def _heading(pose: np.ndarray) -> float:
    return float(geometry.heading(torch.from_numpy(np.asarray(pose, dtype=np.float64))))


def hallucinate(model, clips: list[Clip], config: HallucinatorConfig, fps: float, source=None,
                name_prefix: str = "hallucinated") -> MotionSet:
    """``config.generate.num_sequences`` new sequences from ``clips`` (see the module docstring)."""
    g = config.generate
    context = config.train.context
    if g.key_interval < 2:
        raise InputError(source, f"hallucinate.generate.key_interval must be at least 2, got {g.key_interval}")
    if g.key_interval - 1 > config.train.gap_max:
        raise InputError(source, f"hallucinate.generate.key_interval {g.key_interval} leaves gaps of "
                                 f"{g.key_interval - 1} frames, longer than the model's gap_max {config.train.gap_max}")
    if g.sequence_frames <= context:
        raise InputError(source, f"hallucinate.generate.sequence_frames ({g.sequence_frames}) must exceed the "
                                 f"{context} context frames")
    if not clips:
        raise InputError(source, "no clean clip to draw key frames from")
    groups = sorted({c.source for c in clips})
    by_group = [[i for i, c in enumerate(clips) if c.source == s] for s in groups]
    if len(groups) < 2:
        # One source clip: different sequences (or runs) of it are the best there is.
        groups = [f"{c.name}@{c.start}" for c in clips]
        by_group = [[i] for i in range(len(clips))]
        if len(groups) < 2:
            raise InputError(source, "hallucination mixes key frames of different clips, and the motion has one")
    pool = DisplacementPool(clips, g.key_interval)
    if not len(pool):
        raise InputError(source, "every clean clip is a single frame: no root displacement to draw")
    rng = np.random.default_rng([g.seed, 11])
    noise_generator = torch.Generator().manual_seed(int(np.random.SeedSequence([g.seed, 12]).generate_state(1)[0]))
    n = g.num_sequences
    sequences, records, group_of_last = [], [], []
    for i in range(n):
        group = int(rng.integers(len(groups)))
        clip = clips[by_group[group][int(rng.integers(len(by_group[group])))]]
        start = int(rng.integers(0, max(1, len(clip.joints) - context + 1)))
        frames = pad_context(clip.joints[start:start + context], context).astype(np.float64)
        used = list(range(start, min(start + context, len(clip.joints))))
        used = [used[0]] * (context - len(used)) + used
        turn = rng.uniform(-math.pi, math.pi)
        last = frames[-1]
        origin = np.array([last[skeleton.ROOT, 0], last[skeleton.ROOT, 1], 0.0])
        rot = geometry.yaw_matrix(torch.tensor(turn, dtype=torch.float64)).numpy()
        sequences.append((frames - origin) @ rot.T)
        records.append([[k, clip.source, clip.name, clip.source_frame(f)] for k, f in enumerate(used)])
        group_of_last.append(group)

    gap = g.key_interval - 1
    while len(sequences[0]) < g.sequence_frames:
        keys, key_records = [], []
        moves = pool.draw(rng, n)
        for i in range(n):
            choices = [k for k in range(len(groups)) if k != group_of_last[i]]
            group = choices[int(rng.integers(len(choices)))]
            clip = clips[by_group[group][int(rng.integers(len(by_group[group])))]]
            f = int(rng.integers(len(clip.joints)))
            last = sequences[i][-1]
            h = _heading(last)
            c, s = math.cos(h), math.sin(h)
            dx, dy, dturn = moves[i]
            root = last[skeleton.ROOT, :2] + np.array([c * dx - s * dy, s * dx + c * dy])
            root = root + rng.normal(0.0, g.offset_jitter, size=2) if g.offset_jitter > 0 else root
            heading = h + dturn + rng.uniform(-1, 1) * math.radians(g.yaw_jitter_deg)
            keys.append(_place(clip.joints[f], heading, root))
            key_records.append([clip.source, clip.name, clip.source_frame(f)])
            group_of_last[i] = group
        ctx = np.stack([s[-context:] for s in sequences])
        fill = inbetween(model, ctx, np.stack(keys), gap, g.noise, noise_generator)
        if g.lift_to_ground:
            fill[..., 2] -= np.minimum(fill[..., 2].min(axis=-1, keepdims=True), 0.0)
        for i in range(n):
            at = len(sequences[i]) + gap
            sequences[i] = np.concatenate([sequences[i], fill[i], keys[i][None]])
            records[i].append([at, *key_records[i]])

    names = [f"{name_prefix}/{i:04d}" for i in range(n)]
    joints, known = [], []
    for i in range(n):
        seq = sequences[i][:g.sequence_frames].astype(np.float32)
        records[i] = [r for r in records[i] if r[0] < g.sequence_frames]
        mark = np.zeros(len(seq), dtype=np.uint8)
        mark[[r[0] for r in records[i]]] = 1
        joints.append(seq)
        known.append(mark)
    return MotionSet.from_sequences(
        names, [{"joints_3d": j, "key_frame": k} for j, k in zip(joints, known)],
        per_sequence={"fps": np.full(n, float(fps))}, fps=float(fps),
        attrs={"key_frames": dict(zip(names, records)),
               "key_frame_columns": ["frame", "source", "sequence", "source_frame"],
               "key_interval": g.key_interval})
