"""The hallucinator: motion in-betweening, and new motion from key frames of different clips.

Modules: :mod:`.config` (the ``hallucinate`` config section, torch-free), :mod:`.geometry`
(heading frames, interpolation baselines, bone lengths), :mod:`.models` (the transformer
``delta`` model and the recurrent ``rmib`` reference), :mod:`.discriminator` (RMIB's
short/long window critics, LSGAN), :mod:`.data` (clean clips cut at fail-safe frames,
training windows, root displacements), :mod:`.train`, :mod:`.inference` (in-betweening and
gap filling), :mod:`.generate` (hallucination), :mod:`.evaluation` (the benchmark's
metrics), :mod:`.checkpoint`, :mod:`.gapfile` (NaN-tolerant npz / store reading),
:mod:`.jobs` (file-to-file entry points of the CLI and the stage). See ``docs/hallucinator.md``.
"""
