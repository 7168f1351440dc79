"""What every stage shares: the profile, with params.yaml's ``overrides`` merged over it."""

import argparse
import importlib.util
from pathlib import Path

import pytest

from posetriplet.errors import InputError

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def common():
    spec = importlib.util.spec_from_file_location("stage_common", ROOT / "stages" / "common.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_params_overrides_reach_every_stage_config(common, tmp_path, monkeypatch):
    params = tmp_path / "params.yaml"
    params.write_text("profile: smoke\noverrides: {train: {steps: 7}, estimator: {channels: 24}}\n")
    monkeypatch.setattr(common, "PARAMS_YAML", params)
    config = common.config_from(argparse.Namespace(profile="smoke"))
    assert config.train.steps == 7 and config.estimator.channels == 24
    params.write_text("profile: smoke\noverrides: {}\n")
    assert common.config_from(argparse.Namespace(profile="smoke")).train.steps != 7


def test_the_repository_params_override_nothing(common):
    assert common.params_overrides() == {}


def test_bad_overrides_are_one_line_errors(common, tmp_path, monkeypatch):
    params = tmp_path / "params.yaml"
    monkeypatch.setattr(common, "PARAMS_YAML", params)
    params.write_text("overrides: [1, 2]\n")
    with pytest.raises(InputError, match="overrides must be a mapping"):
        common.config_from(argparse.Namespace(profile="smoke"))
    params.write_text("overrides: {train: {stepz: 3}}\n")
    with pytest.raises(InputError, match="unknown field 'stepz'"):
        common.config_from(argparse.Namespace(profile="smoke"))
