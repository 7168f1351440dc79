"""The estimator P: VideoPose3D's temporal conv net lifting 2D keypoints to 3D.

Modules: :mod:`.config` (the ``estimator`` and ``train`` config sections, torch-free),
:mod:`.model` (the network, both forms), :mod:`.data` (ray-slope inputs, flips, windows),
:mod:`.train` (losses and the training loop), :mod:`.inference` (whole sequences),
:mod:`.world` (camera frame -> world frame for the imitator), :mod:`.checkpoint`,
:mod:`.jobs` (file-to-file entry points of the CLI and the stages), :mod:`.threads`.
See ``docs/estimator.md``.
"""
