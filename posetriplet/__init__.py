"""posetriplet: self-supervised 3D human pose estimation by co-evolving an estimator,
an imitator and a hallucinator (PoseTriplet, CVPR 2022), on a laptop-class CPU."""

__version__ = "0.1.0"
