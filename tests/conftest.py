"""Fixtures shared across the suite: the demo mocap as arrays and the demo subject's humanoid."""

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "disable")

DATA = os.path.join(os.path.dirname(__file__), "..", "data", "deepmimic_h36m17.npz")


@pytest.fixture(scope="session")
def demo():
    """``{clip: (joints (T, 17, 3) float64, fps)}`` of the demo mocap, at each clip's own rate."""
    data = np.load(DATA)
    return {str(n): (data[n].astype(np.float64), float(f)) for n, f in zip(data["clip_names"], data["fps"])}


@pytest.fixture(scope="session")
def humanoid(demo):
    """The demo subject: a humanoid fitted to the demo mocap, as imitating known mocap does
    (the self-supervised pipeline uses the default body instead: it has no 3D to fit)."""
    from posetriplet.humanoid import Humanoid

    return Humanoid.from_motion([joints for joints, _ in demo.values()])
