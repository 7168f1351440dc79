"""Where every artifact of the pipeline lives (relative to the repository root)."""

from __future__ import annotations

from pathlib import PurePosixPath as P

ARTIFACTS = P("artifacts")
DATA = ARTIFACTS / "data"

#: Unlabeled 2D of the training clips (the self-supervised input).
TRAIN_2D = DATA / "train_2d.zarr"
#: Test clips: 2D input and 3D ground truth.
TEST = DATA / "test.zarr"


def round_dir(k: int) -> P:
    """Folder of dual-loop round ``k``'s artifacts."""
    if k < 0:
        raise ValueError(f"round must be >= 0, got {k}")
    return ARTIFACTS / f"round_{k}"
