"""The project's one user-facing error type.

Anything wrong with a user's input (a file, a store, a config) raises :class:`InputError`
with a one-line message that names the file and the problem. The CLI and the DVC stages
print it as ``error: <message>`` and exit with status 2, without a traceback.
"""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """Bad user input; the message is one line that names the file and what is wrong."""

    def __init__(self, source: str | Path | None, problem: str):
        self.source = None if source is None else str(source)
        self.problem = problem
        super().__init__(f"{self.source}: {problem}" if self.source else problem)

    def __reduce__(self):
        # Raised in a worker process (a process pool, a collector), it must survive pickling.
        return type(self), (self.source, self.problem)
