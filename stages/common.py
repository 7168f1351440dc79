"""What every stage entry shares: arguments, config resolution, error handling."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Callable

# Stages run as scripts (`python stages/NAME.py`); make the checkout importable.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "disable")

from posetriplet.config import Config, load_config  # noqa: E402
from posetriplet.errors import InputError  # noqa: E402


def parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--profile", default="default", help="config profile in configs/ (or a YAML path)")
    p.add_argument("--round", type=int, default=0, help="dual-loop round this run belongs to")
    return p


PARAMS_YAML = Path(__file__).resolve().parents[1] / "params.yaml"


def params_overrides() -> dict:
    """``overrides`` of ``params.yaml``: settings merged over the profile, so that ``dvc exp run
    -S overrides.train.steps=500`` varies one setting of every stage (``docs/scale-out.md``)."""
    import yaml

    if not PARAMS_YAML.exists():
        return {}
    overrides = (yaml.safe_load(PARAMS_YAML.read_text()) or {}).get("overrides") or {}
    if not isinstance(overrides, dict):
        raise InputError(PARAMS_YAML, f"overrides must be a mapping of profile settings, got {overrides!r}")
    return overrides


def config_from(args) -> Config:
    return load_config(args.profile, params_overrides())


def run(main: Callable[[], None]) -> None:
    """Run a stage's ``main``; user errors print one line and exit 2."""
    try:
        main()
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
