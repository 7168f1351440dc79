"""Skeleton animations (GIF) for looking at motion: 3D and 2D, several side by side.

Drawing uses matplotlib's Agg canvas (no display, no pyplot state) and Pillow writes the
GIF, atomically. Bones are coloured by side: left blue, right red, centre grey. The 3D
view follows the root horizontally so travelling motion stays in frame; the moving axis
ticks show the travel.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from . import skeleton
from .store import atomic_path

LEFT_COLOR, RIGHT_COLOR, CENTER_COLOR = "#1f5fbf", "#d62728", "#555555"


def _bone_colors() -> list[str]:
    left, right = set(skeleton.LEFT_JOINTS), set(skeleton.RIGHT_JOINTS)
    return [LEFT_COLOR if c in left else RIGHT_COLOR if c in right else CENTER_COLOR
            for _, c in skeleton.BONES]


def camera_to_display(joints_camera: np.ndarray) -> np.ndarray:
    """Camera-frame joints (x right, y down, z forward) as a Z-up scene: ``(x, z, -y)``."""
    j = np.asarray(joints_camera)
    return np.stack([j[..., 0], j[..., 2], -j[..., 1]], axis=-1)


def _check(sequences, titles, dims):
    if not sequences:
        raise ValueError("nothing to render")
    if titles is not None and len(titles) != len(sequences):
        raise ValueError(f"{len(titles)} titles for {len(sequences)} sequences")
    out = []
    for s in sequences:
        s = np.asarray(s, dtype=np.float64)
        if s.ndim != 3 or s.shape[1:] != (skeleton.NUM_JOINTS, dims) or len(s) == 0:
            raise ValueError(f"expected (T, {skeleton.NUM_JOINTS}, {dims}) joints, got {s.shape}")
        out.append(s)
    return out, list(titles) if titles is not None else [""] * len(out)


def _frame_indices(lengths, max_frames, stride):
    total = max(lengths)
    indices = np.arange(0, total, max(1, int(stride)))
    if max_frames is not None and len(indices) > max_frames:
        indices = indices[:max_frames]
    return indices


def _save_gif(images, out_path, fps, stride):
    from PIL import Image

    duration = max(20, int(round(1000.0 * max(1, stride) / float(fps))))
    frames = [Image.fromarray(im) for im in images]
    with atomic_path(out_path) as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:], duration=duration,
                       loop=0, optimize=False)
    return Path(out_path)


def render_skeletons(sequences: Sequence[np.ndarray], titles: Sequence[str] | None, out_path: str | Path,
                     fps: float = 30.0, *, frame: str = "world", radius: float = 1.0,
                     max_frames: int | None = None, stride: int = 1, panel_inches: float = 3.2,
                     dpi: int = 80) -> Path:
    """Animate 3D skeletons ``(T, 17, 3)`` side by side into a GIF at ``out_path``.

    Args:
        sequences: one array per panel; shorter ones hold their last frame.
        titles: one title per panel (or ``None``).
        fps: frame rate of the sequences (the GIF plays in real time).
        frame: ``"world"`` (metres, Z up) or ``"camera"`` (x right, y down, z forward;
            drawn upright, depth going into the picture).
        radius: half-width (metres) of the view around the root.
        max_frames, stride: draw at most ``max_frames`` frames, every ``stride``-th.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if frame not in ("world", "camera"):
        raise ValueError(f"frame must be 'world' or 'camera', got {frame!r}")
    seqs, titles = _check(sequences, titles, 3)
    if frame == "camera":
        seqs = [camera_to_display(s) for s in seqs]
    fig = Figure(figsize=(panel_inches * len(seqs), panel_inches), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    colors = _bone_colors()
    panels = []
    for i, (seq, title) in enumerate(zip(seqs, titles)):
        ax = fig.add_subplot(1, len(seqs), i + 1, projection="3d")
        ax.set_title(title, fontsize=8)
        ax.view_init(elev=15.0, azim=-70.0)
        ax.set_box_aspect((1, 1, 1), zoom=1.25)
        ax.tick_params(labelsize=5, pad=0)
        lines = [ax.plot([], [], [], color=c, lw=2)[0] for c in colors]
        floor = float(seq[..., 2].min())
        panels.append((ax, seq, lines, floor))
    fig.subplots_adjust(left=0, right=1, bottom=0, top=0.92, wspace=0)
    parents, children = np.array(skeleton.BONES).T
    images = []
    for t in _frame_indices([len(s) for s in seqs], max_frames, stride):
        for ax, seq, lines, floor in panels:
            pose = seq[min(t, len(seq) - 1)]
            for line, p, c in zip(lines, parents, children):
                line.set_data_3d(pose[[p, c], 0], pose[[p, c], 1], pose[[p, c], 2])
            root = pose[skeleton.ROOT]
            ax.set_xlim(root[0] - radius, root[0] + radius)
            ax.set_ylim(root[1] - radius, root[1] + radius)
            ax.set_zlim(floor, floor + 2 * radius)
        canvas.draw()
        images.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
    return _save_gif(images, out_path, fps, stride)


def render_keypoints_2d(sequences: Sequence[np.ndarray], titles: Sequence[str] | None, out_path: str | Path,
                        fps: float = 30.0, *, image_sizes: Sequence | None = None,
                        confidences: Sequence[np.ndarray] | None = None, max_frames: int | None = None,
                        stride: int = 1, panel_inches: float = 3.2, dpi: int = 80) -> Path:
    """Animate 2D keypoints ``(T, 17, 2)`` (pixels, y down) side by side into a GIF.

    ``image_sizes`` (one ``(w, h)`` per panel) sets each panel's extent, else the
    keypoints' bounding box; joints with confidence 0 (repaired or missing) are drawn
    as hollow circles.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    seqs, titles = _check(sequences, titles, 2)
    fig = Figure(figsize=(panel_inches * len(seqs), panel_inches), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    colors = _bone_colors()
    panels = []
    for i, (seq, title) in enumerate(zip(seqs, titles)):
        ax = fig.add_subplot(1, len(seqs), i + 1)
        ax.set_title(title, fontsize=8)
        if image_sizes is not None and image_sizes[i] is not None:
            w, h = (float(v) for v in image_sizes[i])
            ax.set_xlim(0, w)
            ax.set_ylim(h, 0)
        else:
            lo, hi = seq.reshape(-1, 2).min(0), seq.reshape(-1, 2).max(0)
            pad = 0.1 * float((hi - lo).max() + 1.0)
            ax.set_xlim(lo[0] - pad, hi[0] + pad)
            ax.set_ylim(hi[1] + pad, lo[1] - pad)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=5)
        lines = [ax.plot([], [], color=c, lw=2)[0] for c in colors]
        missing = ax.plot([], [], "o", mfc="none", mec="k", ms=5)[0]
        conf = None if confidences is None or confidences[i] is None else np.asarray(confidences[i])
        panels.append((seq, lines, missing, conf))
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.06, top=0.92, wspace=0.25)
    parents, children = np.array(skeleton.BONES).T
    images = []
    for t in _frame_indices([len(s) for s in seqs], max_frames, stride):
        for seq, lines, missing, conf in panels:
            k = min(t, len(seq) - 1)
            pose = seq[k]
            for line, p, c in zip(lines, parents, children):
                line.set_data(pose[[p, c], 0], pose[[p, c], 1])
            gone = conf[k] <= 0 if conf is not None else np.zeros(len(pose), bool)
            missing.set_data(pose[gone, 0], pose[gone, 1])
        canvas.draw()
        images.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
    return _save_gif(images, out_path, fps, stride)
