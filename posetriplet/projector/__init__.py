"""3D motion -> 2D-3D training pairs: heuristic random cameras and learned (GAN) cameras.

Modules: :mod:`.config` (the ``project`` config section, torch-free), :mod:`.heuristic`
(vectorised random cameras, fresh-camera training windows, bone-length augmentation),
:mod:`.learned` (camera generator, 2D window discriminator, LSGAN training),
:mod:`.project` (the ``project`` transform mixing both). See ``docs/estimator.md``.
"""
