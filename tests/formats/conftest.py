"""Fixtures writing the hand-made mocap files of ``mocap_samples.py`` (kept importable by
the tests of this folder and of ``tests/cli``)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from mocap_samples import LAFAN_JOINTS, amc_text, asf_text, bvh_text, random_motion  # noqa: E402


@pytest.fixture
def write_bvh_file(tmp_path):
    """``write(name, joints=LAFAN_JOINTS, motion=None, **bvh_text options) -> path``."""
    def write(name="walk.bvh", joints=LAFAN_JOINTS, motion=None, **options):
        motion = random_motion(joints) if motion is None else motion
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(bvh_text(joints, motion, **options))
        return path
    return write


@pytest.fixture
def write_asf_amc(tmp_path):
    """``write(frames, asf_name="test.asf", amc_name="test_01.amc", **asf options) -> amc path``."""
    def write(frames, asf_name="test.asf", amc_name="test_01.amc", header=":DEGREES", **options):
        (tmp_path / asf_name).write_text(asf_text(**options))
        amc = tmp_path / amc_name
        amc.write_text(amc_text(frames, header=header))
        return amc
    return write
