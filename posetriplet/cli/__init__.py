"""The ``posetriplet`` command.

Each command group is a module of this package with a ``register(subparsers)`` function
that adds its sub-commands; every sub-command sets ``func`` (``args -> int | None``) as
its default. :data:`COMMAND_MODULES` lists the modules; a missing one fails at start-up.

User errors (:class:`posetriplet.errors.InputError`, a missing file) print one line
``error: ...`` and exit with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from ..errors import InputError

#: Command-group modules, in the order their commands appear in ``--help``.
COMMAND_MODULES: tuple[str, ...] = (
    "data",
    "imitator",
    "estimator",
    "hallucinator",
)


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="posetriplet",
        description="Self-supervised 3D human pose estimation (PoseTriplet) on a CPU.")
    parser.add_argument("--version", action="version", version=f"posetriplet {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "disable")
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError, PermissionError) as e:
        print(f"error: {e.filename}: {e.strerror.lower() if e.strerror else e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
