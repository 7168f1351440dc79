"""The dual-loop round graph: which stage reads which artifact, and where each lives.

:mod:`pipeline.graph` is the single source of truth; ``dvc.yaml`` is generated from it
(``python -m pipeline write``) and a test checks the two agree
(``python -m pipeline check``). Stages ask :mod:`pipeline.paths` for artifact paths.
"""
