"""Importers and exporters between foreign files and motion stores.

:data:`IMPORTERS` maps a format name to ``(path, **options) -> MotionSet``;
:data:`EXPORTERS` maps a format name to ``(motion, path) -> None``. Unknown names fail
loudly via :func:`importer` / :func:`exporter`. File formats are documented in
``docs/formats.md``.
"""

from __future__ import annotations

import difflib
import zipfile
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import InputError
from ..store import MotionSet, read_store
from .bvh import export_bvh
from .demo import load_demo_mocap
from .keypoints import export_keypoints, import_keypoints
from .videopose3d import import_custom, import_h36m_2d, import_h36m_3d

IMPORTERS: dict[str, Callable] = {
    "demo": load_demo_mocap,
    "npz": import_keypoints,
    "vp3d-h36m-2d": import_h36m_2d,
    "vp3d-h36m-3d": import_h36m_3d,
    "vp3d-custom": import_custom,
}
EXPORTERS: dict[str, Callable] = {
    "bvh": export_bvh,
    "npz": export_keypoints,
}


def _lookup(table: dict, kind: str, name: str):
    if name not in table:
        close = difflib.get_close_matches(name, list(table), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise InputError(None, f"unknown {kind} format {name!r}{hint}; known: {', '.join(sorted(table))}")
    return table[name]


def importer(name: str) -> Callable:
    """The importer registered as ``name``."""
    return _lookup(IMPORTERS, "import", name)


def exporter(name: str) -> Callable:
    """The exporter registered as ``name``."""
    return _lookup(EXPORTERS, "export", name)


def load_motion(path: str | Path) -> MotionSet:
    """A motion store, a keypoint npz (``docs/formats.md``) or the demo mocap npz, by what
    ``path`` is."""
    path = Path(path)
    if path.is_dir():
        return read_store(path)
    if not path.exists():
        raise InputError(path, "no such file or store")
    if path.suffix == ".npz" and _is_demo_mocap(path):
        return load_demo_mocap(path)
    return import_keypoints(path)


def _is_demo_mocap(path: Path) -> bool:
    try:
        with np.load(path, allow_pickle=False) as data:
            return "clip_names" in data.files
    except (zipfile.BadZipFile, ValueError, OSError):
        return False  # the keypoint importer reports what is wrong with the file
