"""Videos of the simulated humanoid beside its reference.

With an OpenGL backend (``MUJOCO_GL=egl``, set before MuJoCo is imported) both the simulated
``qpos`` and the reference ``qpos`` are rendered by MuJoCo from the same tracking camera and
put side by side in an animated GIF. Where no GL is available (``MUJOCO_GL=disable``, no EGL
driver), the same comparison is drawn as skeletons of the two motions' H36M joints with
:func:`posetriplet.render.render_skeletons`. Either way the file is written atomically and the
function says which kind it made.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..store import atomic_path


def _mujoco_frames(model, qpos_list, titles, width, height, indices, distance, elevation, azimuth):
    import mujoco
    from PIL import Image, ImageDraw

    renderer = mujoco.Renderer(model, height, width)  # raises where there is no GL context
    try:
        datas = [mujoco.MjData(model) for _ in qpos_list]
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.distance, camera.elevation, camera.azimuth = distance, elevation, azimuth
        frames = []
        for t in indices:
            panels = []
            for data, qpos, title in zip(datas, qpos_list, titles):
                data.qpos[:] = qpos[min(t, len(qpos) - 1)]
                mujoco.mj_forward(model, data)
                camera.lookat[:] = [data.qpos[0], data.qpos[1], 0.9]
                renderer.update_scene(data, camera=camera)
                image = Image.fromarray(renderer.render())
                ImageDraw.Draw(image).text((6, 4), f"{title}  {t}", fill=(255, 255, 255))
                panels.append(np.asarray(image))
            frames.append(np.concatenate(panels, axis=1))
        return frames
    finally:
        renderer.close()


def render_imitation(out_path: str | Path, humanoid, simulated_qpos: np.ndarray, reference_qpos: np.ndarray | None,
                     fps: float, *, titles=("simulated", "reference"), width: int = 320, height: int = 240,
                     max_frames: int | None = 150, stride: int = 1, distance: float = 3.5,
                     elevation: float = -12.0, azimuth: float = 120.0) -> tuple[Path, str]:
    """Animate ``simulated_qpos`` beside ``reference_qpos`` (both ``(T, nq)``) into a GIF.

    With ``reference_qpos=None`` (round 0: there is no reference pose) only the simulation is drawn.

    Returns ``(path, kind)`` with ``kind`` ``"mujoco"`` (rendered bodies) or ``"skeleton"``
    (the no-GL fallback).
    """
    from PIL import Image

    out_path = Path(out_path)
    qpos_list = [np.asarray(simulated_qpos, dtype=np.float64)]
    if reference_qpos is not None:
        qpos_list.append(np.asarray(reference_qpos, dtype=np.float64))
    titles = list(titles)[:len(qpos_list)]
    length = max(len(q) for q in qpos_list)
    indices = list(range(0, length, max(1, stride)))[:max_frames]
    try:
        frames = _mujoco_frames(humanoid.model, qpos_list, titles, width, height, indices,
                                distance, elevation, azimuth)
    except Exception:  # no GL backend: any of several errors, depending on MUJOCO_GL
        from ..render import render_skeletons

        joints = [humanoid.forward_kinematics(q) for q in qpos_list]
        path = render_skeletons(joints, list(titles), out_path, fps, max_frames=max_frames, stride=stride)
        return Path(path), "skeleton"
    images = [Image.fromarray(f) for f in frames]
    duration = int(round(1000.0 * max(1, stride) / fps))
    with atomic_path(out_path) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0)
    return out_path, "mujoco"
