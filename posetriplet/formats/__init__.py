"""Importers and exporters between foreign files and motion stores.

:data:`IMPORTERS` maps a format name to ``(path, **options) -> MotionSet``;
:data:`EXPORTERS` maps a format name to ``(motion, path) -> None``. Unknown names fail
loudly via :func:`importer` / :func:`exporter`. :func:`load_motion` is the one loader every
command that takes motion uses: it tells the format from the path. File formats are
documented in ``docs/formats.md``.
"""

from __future__ import annotations

import difflib
import zipfile
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import InputError
from ..store import MotionSet, read_store
from .asf_amc import import_asf_amc
from .bvh import export_bvh, import_bvh
from .demo import load_demo_mocap
from .keypoints import export_keypoints, import_keypoints
from .videopose3d import import_custom, import_h36m_2d, import_h36m_3d

IMPORTERS: dict[str, Callable] = {
    "asf-amc": import_asf_amc,
    "bvh": import_bvh,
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
    """Any motion file, by what ``path`` is:

    - a motion store (a folder with ``zarr.json``);
    - ``.bvh``: :func:`import_bvh`; ``.amc``: :func:`import_asf_amc` with the ``.asf``
      found beside it (``.asf`` alone is refused: it holds no motion);
    - ``.npz``: the demo mocap when it has ``clip_names``, else a keypoint npz;
    - a folder of ``.bvh`` and/or ``.amc`` files (a CMU subject folder, a LAFAN1 folder):
      every file below it, one sequence each, named by its path below the folder.

    Mocap files load with the importers' defaults (units detected, Y up, the built-in
    skeleton conventions, the file's frame rate; AMC 120 fps); for other settings import
    them into a store first (``posetriplet import ... --units ... --joint-map ...``).
    """
    path = Path(path)
    if path.is_dir():
        if (path / "zarr.json").is_file():
            return read_store(path)
        suffixes = {p.suffix.lower() for p in path.rglob("*") if p.is_file()}
        parts = ([import_bvh(path)] if ".bvh" in suffixes else []) + \
                ([import_asf_amc(path)] if ".amc" in suffixes else [])
        if not parts:
            return read_store(path)  # says what is wrong with a folder that is not a store
        if len(parts) == 1:
            return parts[0]
        clash = sorted(set(parts[0].names) & set(parts[1].names))
        if clash:
            raise InputError(path, f"{clash[0]!r} is both a .bvh and an .amc file; rename one")
        joined = MotionSet.concatenate(parts)
        joined.attrs = {"source_file": path.name, "source_format": "bvh + asf-amc",
                        "files": {n: _file_info(part, n) for part in parts for n in part.names}}
        return joined
    if not path.exists():
        raise InputError(path, "no such store" if path.suffix == ".zarr" else "no such file or store")
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        return import_bvh(path)
    if suffix in (".amc", ".asf"):
        return import_asf_amc(path)
    if suffix == ".npz" and _is_demo_mocap(path):
        return load_demo_mocap(path)
    return import_keypoints(path)


def _file_info(motion: MotionSet, name: str) -> dict:
    if "files" in motion.attrs:
        return motion.attrs["files"][name]
    return {k: v for k, v in motion.attrs.items() if k not in ("source_file", "source_format")}


def _is_demo_mocap(path: Path) -> bool:
    try:
        with np.load(path, allow_pickle=False) as data:
            return "clip_names" in data.files
    except (zipfile.BadZipFile, ValueError, OSError):
        return False  # the keypoint importer reports what is wrong with the file
