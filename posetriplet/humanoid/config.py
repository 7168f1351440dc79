"""Configuration of the simulated humanoid (kept free of heavy imports)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class HumanoidConfig:
    """The simulated humanoid and its physics settings."""

    bone_lengths: tuple[float, ...] | None = None
    """16 bone lengths in ``skeleton.BONES`` order (metres); ``None``: the default body
    (Human3.6M S1, ``humanoid.model.DEFAULT_BONE_LENGTHS``)."""
    body_mass: float | None = None
    """Total mass in kg; ``None``: 22 kg/m^2 times the squared standing height."""
    timestep: float = 1.0 / 150.0
    """Physics timestep (s). Measured (``benchmarks/imitator_baseline.py``): with implicit
    servo damping, 1/150 s tracks as well as 1/300-1/600 s and never diverged under random
    actions; 1/60 s diverged on dance_a."""
    integrator: str = "implicitfast"
    """MuJoCo integrator: implicit damping keeps the stiff PD servos stable at this timestep."""
    solver_iterations: int = 20
    """Constraint-solver iterations (Newton converges in a few; fewer = faster)."""
    friction: float = 1.0
    """Sliding friction coefficient of every contact."""
    kp_scale: float = 1.0
    """Multiplier on every PD servo's stiffness (the per-joint gains are in ``SERVO_GAINS``)."""
    damping_ratio: float = 0.1
    """Servo damping as a fraction of its stiffness: ``kv = damping_ratio * kp`` (seconds)."""
    torque_limit: float = 1.5
    """Servo torque saturates at ``torque_limit * kp`` (i.e. at this many radians of error)."""
    armature: float = 0.1
    """Rotor inertia added to every hinge (kg m^2). It damps what the 30 Hz hold of the PD
    targets excites in the light distal joints: on held-out clean mocap the controller's
    jitter is 1.23x the reference's at 0.02 and 1.05x at 0.1 (P1 45.5 -> 43.4 mm). More (0.2-0.3:
    1.00-0.96x) slowed what PPO adds to the controller on a small budget (docs/imitator.md,
    "Joint armature and clean-motion jitter")."""
    arm_armature: float | None = None
    """Armature of the shoulder and elbow hinges (kg m^2); ``None``: ``armature``. Measured
    only (``benchmarks/imitator_jitter.py``): 0.5 takes the controller's wrists from 1.4x to
    1.25x the reference's jitter, and its held-out P1 from 43.1 to 44.4 mm."""
    contact_solref: tuple[float, float] | None = None
    """MuJoCo ``solref`` (time constant s, damping ratio) of every contact; ``None``: MuJoCo's
    (0.02, 1). Measured only, like ``arm_armature``: (0.04, 1) takes the root's jitter from 1.43x
    to 1.33x the reference's, P1 from 43.1 to 43.9 mm."""
    friction_cone: str = "pyramidal"
    """MuJoCo's friction cone, ``pyramidal`` (its default) or ``elliptic``."""
    impratio: float = 1.0
    """MuJoCo ``impratio`` (its default 1): the ratio of frictional to normal constraint
    impedance; larger values make friction harder, i.e. let contacts slip less. Measured only
    (docs/imitator.md, "Foot skating is the slip of planted feet"): neither it nor the elliptic
    cone brings the controller's foot skating to the reference's."""
    ankle_height: float = 0.055
    """Height of the ankle joint above the sole (m); the foot box spans it."""
    foot_length: float = 0.24
    """Foot box length, heel to toe (m), before scaling by height / 1.6 m."""

    def __post_init__(self):
        from ..errors import InputError

        if self.friction_cone not in ("pyramidal", "elliptic"):
            raise InputError("imitator.humanoid.friction_cone",
                             f"must be 'pyramidal' or 'elliptic', got {self.friction_cone!r}")
        if not self.impratio > 0:
            raise InputError("imitator.humanoid.impratio", f"must be positive, got {self.impratio!r}")
        if self.bone_lengths is not None:  # YAML gives a list
            object.__setattr__(self, "bone_lengths", tuple(float(x) for x in self.bone_lengths))
        if self.contact_solref is not None:
            solref = tuple(float(x) for x in self.contact_solref)
            if len(solref) != 2 or solref[0] <= 0 or solref[1] <= 0:
                raise InputError("imitator.humanoid.contact_solref",
                                 f"must be (time constant > 0, damping ratio > 0), got {self.contact_solref!r}")
            object.__setattr__(self, "contact_solref", solref)
