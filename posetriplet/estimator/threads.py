"""Running torch with a chosen number of CPU threads.

On a 2-core machine shared with other work, one thread is faster than two for everything
the estimator does (measured, ``benchmarks/estimator_throughput.py`` at a load of ~3 on 2
cores: width-256 training 6,100 vs 420 frames/s, inference 53,000 vs 26,000 frames/s,
even ``torch.mm`` 119 vs 93 GFLOP/s): with two threads every parallel region waits for
the thread that lost its core. On an idle one two threads are faster (``train_r0`` of the
default profile: 4.2 against 6.2 min; the benchmark's training loop alone 0.88-1.99x, within
the shared machine's noise), so the
default profile trains the estimator on 2 and everything else defaults to 1; a run is
deterministic for a given thread count, and its last bits depend on it. Beside one CPU-bound
process two threads trained 2.1-2.7x slower than one (docs/coevolution.md, "The same seeds,
another machine"): set ``train.num_threads: 1`` on a busy machine.
"""

from __future__ import annotations

import torch
class torch_threads:
    """Context manager: run with ``n`` torch CPU threads (0 = leave as is), then restore."""

    def __init__(self, n: int):
        self.n = int(n)
        self.before = None

    def __enter__(self):
        if self.n > 0:
            self.before = torch.get_num_threads()
            torch.set_num_threads(self.n)
        return self

    def __exit__(self, *exc):
        if self.before is not None:
            torch.set_num_threads(self.before)
        return False
