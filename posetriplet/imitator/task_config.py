"""Configuration of the imitation task (section ``imitator`` of :class:`posetriplet.config.Config`).

Kept free of heavy imports so that loading a config does not load MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import InputError
from ..humanoid.config import HumanoidConfig


@dataclass(frozen=True)
class TrajectoryConfig:
    """Random root paths of round 0."""

    speed_range: tuple[float, float] = (0.3, 1.6)
    """Range of the path speed (m/s), drawn uniformly per path."""
    max_curvature: float = 0.6
    """Largest absolute curvature (1/m) of a segment; 0.6 is a 1.7 m radius turn."""
    straight_probability: float = 0.4
    """Chance that a segment is straight (curvature 0)."""
    segment_seconds: float = 2.0
    """Mean duration of a constant-curvature segment (s)."""
    ramp_seconds: float = 1.0
    """The speed ramps up from 0 over this long at the start of the path (s)."""
    seconds: float = 10.0
    """Length of one path (s); round-0 episodes are truncated at its end."""



@dataclass(frozen=True)
class BootstrapConfig:
    """Procedural round-0 motion (the ``bootstrap`` stage; see :mod:`.bootstrap`)."""

    sequences: int = 64
    """Sequences generated."""
    seconds: float = 8.0
    """Length of each sequence."""
    key_seconds: tuple[float, float] = (0.5, 1.5)
    """Range of the time between two gesture keys."""
    activity: tuple[float, float] = (0.3, 1.4)
    """Range of the per-sequence gesture scale (1 = the spreads of ``GESTURES``)."""
    crouch_probability: float = 0.35
    """Share of sequences that crouch at times."""
    max_crouch: float = 1.0
    """Deepest crouch (1: hips flexed 80 degrees, knees 110)."""
    still_probability: float = 0.25
    """Share of sequences that stay roughly in place (gestures only, no gait)."""
    lean_deg: float = 4.0
    """Standard deviation of the upright root's random pitch and roll, degrees."""
    bend_probability: float = 0.15
    """Share of sequences that bend over from the hips (root pitched up to 100 degrees)."""
    floor_probability: float = 0.2
    """Share of sequences on the floor: lying (prone, supine, on the side) or crawling."""
    tumble_probability: float = 0.1
    """Share of sequences whose root turns through any orientation (rolls, flips, handstands)."""
    seed: int = 0
    """Seed of everything random here."""


#: Values of ``imitator.env.physics`` (:mod:`.physics` resolves ``auto``).
PHYSICS_BACKENDS = ("mujoco", "warp", "auto")


@dataclass(frozen=True)
class EnvConfig:
    """Stepping, actions and observations."""

    control_fps: float = 30.0
    """Control (and reference) rate; references are resampled to it."""
    substeps: int = 5
    """Physics steps per control step; ``substeps * humanoid.timestep`` must be ``1/control_fps``."""
    window: tuple[int, ...] = (-2, -1, 1, 2, 4, 8)
    """Reference frames in the observation, as offsets from the current frame."""
    action_scale: float = 0.5
    """Radians of PD-target residual per unit of action."""
    velocity_feedforward: bool = True
    """Add ``(kv/kp) * reference velocity`` to the PD targets (tracks moving targets)."""
    root_force_scale: float = 1.5
    """Residual root force per unit of action, in body weights."""
    root_torque_scale: float = 0.5
    """Residual root torque per unit of action, in body weight x 1 m."""
    max_episode_steps: int = 300
    """Training episodes are truncated after this many control steps."""
    num_threads: int = 2
    """Threads of ``mujoco.batch.Batch`` (0: all CPUs)."""
    mirrored_training: bool = False
    """Train (``train`` mode) on every reference clip and on its left/right mirror
    (:func:`~posetriplet.humanoid.retarget.mirrored_reference`): twice the motion to generalise
    from, at the same frame budget; rollouts play the clips as given."""
    init_noise: float = 0.0
    """Std (rad) of noise added to the hinge angles at reference state initialisation (train)."""
    start_on_floor: float = 0.0
    """Episode starts and fail-safe resets put the body on the floor: a reference state whose
    lowest point is less than this height (m) above the floor is lowered onto it, one that
    penetrates the floor is lifted out of it (:meth:`~.task.ImitationTask.start_state`). A
    level sole over a toe the mocap stands on, or a clip that begins in mid-step, otherwise
    starts the simulation in the air and drops it (docs/imitator.md, "Starting on the floor").
    0: the reference state as it is."""
    max_joint_speed: float = 100.0
    """A simulation whose joints move faster than this (m/s) counts as diverged."""
    base_controller: bool = False
    """Residual policy learning: add the no-learning controller's action (PD root wrench,
    :class:`~.baseline.BaselinePolicy`) to the policy's before applying it, so that a zero
    action is that controller and the policy learns corrections to it. The residual-force
    reward and the residual force reported are those of the applied (summed, clipped) wrench."""
    physics: str = "mujoco"
    """The physics engine of the batched environment (same task, rewards and observations):
    ``mujoco`` (``mujoco.batch``, C MuJoCo in float64 on ``num_threads`` CPU threads), ``warp``
    (MuJoCo Warp, float32, on the GPU when there is one; needs the ``warp`` extra:
    ``pip install 'posetriplet[warp]'``), or ``auto`` (``warp`` where torch sees CUDA and MuJoCo
    Warp is installed, else ``mujoco``). See docs/imitator.md, "Physics backends"."""

    def __post_init__(self):
        if self.physics not in PHYSICS_BACKENDS:
            raise InputError("config.imitator.env", f"physics {self.physics!r} is not one of "
                                                    f"{', '.join(PHYSICS_BACKENDS)}")


@dataclass(frozen=True)
class RewardWeights:
    """Weight of each reward term (normalised to sum to 1)."""

    pose: float = 0.3
    """Hinge angles."""
    velocity: float = 0.05
    """Hinge velocities."""
    end_effector: float = 0.15
    """Feet, hands and head relative to the root, in the heading frame."""
    foot_relative: float = 0.05
    """Left-to-right foot offset and foot heights."""
    foot_velocity: float = 0.05
    """World velocity of the feet (penalises skating)."""
    root_height: float = 0.05
    """Root height above the floor."""
    orientation: float = 0.1
    """Root rotation (geodesic angle)."""
    linear_velocity: float = 0.05
    """Root linear velocity (world)."""
    angular_velocity: float = 0.05
    """Root angular velocity (world)."""
    residual_force: float = 0.05
    """Penalty on the residual root wrench (the normalised action's norm)."""
    root_position: float = 0.1
    """Root position in the ground plane (global tracking)."""


@dataclass(frozen=True)
class Round0Weights(RewardWeights):
    """Reward weights of round 0 (no reference pose: follow the root path)."""

    pose: float = 0.0
    """Hinge angles (unused in round 0)."""
    velocity: float = 0.0
    """Hinge velocities (unused in round 0)."""
    end_effector: float = 0.0
    """End effectors (unused in round 0)."""
    foot_relative: float = 0.0
    """Relative foot position (unused in round 0)."""
    foot_velocity: float = 0.0
    """Foot velocity (unused in round 0)."""
    root_height: float = 0.15
    """Root height near standing height (stay up)."""
    orientation: float = 0.2
    """Upright, facing along the path."""
    linear_velocity: float = 0.2
    """Root velocity along the path."""
    angular_velocity: float = 0.0
    """Root angular velocity (unused in round 0)."""
    residual_force: float = 0.1
    """Penalty on the residual root wrench."""
    root_position: float = 0.35
    """Root position on the path."""


@dataclass(frozen=True)
class RewardScales:
    """The ``k`` of each term's ``exp(-k d^2)`` (units: 1 / the squared distance)."""

    pose: float = 2.0
    """Per rad^2 summed over hinges."""
    velocity: float = 0.005
    """Per (rad/s)^2 summed over hinges."""
    end_effector: float = 20.0
    """Per m^2 summed over the five end effectors."""
    foot_relative: float = 20.0
    """Per m^2."""
    foot_velocity: float = 0.5
    """Per (m/s)^2 summed over both feet."""
    root_height: float = 100.0
    """Per m^2."""
    orientation: float = 5.0
    """Per rad^2."""
    linear_velocity: float = 1.0
    """Per (m/s)^2."""
    angular_velocity: float = 0.1
    """Per (rad/s)^2."""
    residual_force: float = 1.0
    """Per squared norm of the six normalised wrench actions."""
    root_position: float = 10.0
    """Per m^2."""


@dataclass(frozen=True)
class RewardConfig:
    """Reward terms: weights and scales."""

    weights: RewardWeights = field(default_factory=RewardWeights)
    """Weights when imitating a reference pose."""
    round0_weights: Round0Weights = field(default_factory=Round0Weights)
    """Weights in round 0 (root path only)."""
    scales: RewardScales = field(default_factory=RewardScales)
    """The ``k`` of every term."""
    residual_force_of: str = "applied"
    """Which wrench the ``residual_force`` term penalises: ``applied`` (the policy's plus, with
    ``env.base_controller``, the controller's, clipped: the force the body gets) or ``policy``
    (the policy's own part only: with a base controller, its correction of the controller's
    wrench, so a zero correction scores 1; without one the two are the same)."""


TERMINATION_RULES = ("deviation", "fall", "either")
ORIENTATION_FEEDFORWARDS = ("pelvis", "angular_momentum")
RESIDUAL_FORCE_OF = ("applied", "policy")


@dataclass(frozen=True)
class TerminationConfig:
    """Early termination (train) and fail-safe resets (rollout).

    ``rule`` picks what ends a training episode and what triggers a fail-safe reset (one
    termination) in a rollout:

    - ``deviation``: the head is more than ``max_head_height_error`` above or below the
      reference head, or the mean world-joint error exceeds ``max_joint_error``;
    - ``fall`` (the paper's count, after RFC): the humanoid *fell*, i.e. at least one of

      1. head too low: head height below the lowest reference head height within
         ``fall_window_seconds`` of the frame, minus ``fall_head_margin``;
      2. torso too low: root (pelvis) height below the lowest reference root height within
         that window, minus ``fall_root_margin``;
      3. off its feet: a joint other than the ankles (knee, hip, hand, elbow, head, ...)
         lower than ``support_height`` while the reference keeps every such joint above
         twice that height throughout the window (the reference stands on its feet, the
         body is on its knees, hands, seat or back);

      the window makes the rule tolerate timing error and lets it follow references that
      crouch, bend or lie down (RFC compares with the lowest head of the whole clip, which
      would never count a fall in a clip that lies down at some point);
    - ``either``: a deviation or a fall.
    """

    rule: str = "deviation"
    """``deviation``, ``fall`` or ``either`` (see the class docstring)."""
    max_head_height_error: float = 0.4
    """Deviation: the head this far (m) above or below the reference head."""
    max_joint_error: float = 0.5
    """Deviation: the mean world-joint error above this (m)."""
    fall_window_seconds: float = 0.5
    """Fall: half-width of the window of reference frames whose lowest head and root set the
    height floors."""
    fall_head_margin: float = 0.2
    """Fall: how far (m) the head may sink below the reference's lowest head in the window.
    RFC uses 0.1 below the clip's lowest head; against the window's lowest (higher), 0.1 counted
    posture errors of the baseline controller as falls (12 on the demo clips, 0.2: 1)."""
    fall_root_margin: float = 0.2
    """Fall: how far (m) the root may sink below the reference's lowest root in the window."""
    support_height: float = 0.15
    """Fall: a non-ankle joint below this height (m) supports the body (knee, hand, seat, back)."""
    round0_min_head_fraction: float = 0.6
    """Round 0: terminate when the head drops below this fraction of its standing height."""
    round0_max_root_distance: float = 1.0
    """Round 0: terminate when the root is this far (m) from the path."""


@dataclass(frozen=True)
class ControllerConfig:
    """The no-learning controller (:class:`~.baseline.BaselinePolicy`): its root wrench and
    how much of it the legs carry."""

    gravity_fraction: float = 0.9
    """Upward feed-forward force, in body weights."""
    position_frequency: float = 1.0
    """Natural frequency (Hz) of the root position PD (critically damped)."""
    orientation_frequency: float = 2.0
    """Natural frequency (Hz) of the root orientation PD (critically damped)."""
    tilt_inertia: float = 4.0
    """Effective inertia (kg m^2) against which roll and pitch are controlled."""
    yaw_inertia: float = 0.5
    """Effective inertia (kg m^2) against which yaw is controlled (the pelvis turns the
    legs and trunk only through the servos, so it is much smaller)."""
    orientation_feedforward: str = "pelvis"
    """What the root torque feeds forward: ``pelvis``, the reference pelvis's angular
    acceleration times the effective inertias above; ``angular_momentum``, a share
    (``angular_momentum_share``) of the rate of change of the reference's whole-body angular
    momentum about its centre of mass (docs/imitator.md, "Feeding the body's angular momentum
    forward")."""
    angular_momentum_share: float = 0.5
    """With ``orientation_feedforward: angular_momentum``: the share of the reference's
    angular-momentum rate the root torque supplies (the floor, through the feet, gives the
    rest)."""
    leg_support: float = 0.0
    """Share (0-1) of the root force that is carried through the legs where a foot is on the
    floor: that share is split over the supporting feet and turned into leg joint torques
    (Jacobian transpose, added to the PD targets as ``torque / kp``), so the floor, not the
    residual wrench, holds the body up; what the feet cannot give (pulling, beyond friction,
    in flight), the rest of the share and the balance moment stay in the residual wrench."""
    contact_height: float = 0.01
    """A corner of a sole touches the floor within this height of it (m); a foot with a
    touching corner supports."""
    partial_contact: bool = True
    """A foot on its heel, toe or edge takes the share of its force that its touching corners
    are of four (flat: all of it); ``False``: any touching foot takes all of it."""
    friction_share: float = 0.5
    """Horizontal force a supporting foot may take, as a share of its vertical force."""
    support_point: str = "sole"
    """Where a supporting foot's force acts: ``ankle``, or ``sole``: the point of the sole
    nearest to the wanted centre of pressure (the ankle servos then shift it)."""

    pivot_friction: float = 0.0
    """With ``leg_support``: the share of a supporting sole's friction moment against a pivot
    (its touching corners sliding round their centre) that the root torque feeds forward while
    the reference turns that foot about the vertical. A box sole flat on the floor resists a
    turn with about ``friction x load x corner radius``, where a human foot pivots on its ball
    (docs/imitator.md, "Pivoting feet")."""
    pivot_rate: float = 1.0
    """Reference foot turn rate (rad/s) at and above which the whole share is fed forward
    (below it, in proportion)."""
    implicit_yaw_damping: bool = False
    """The yaw share of the orientation PD's damping, ``2 x 2 pi orientation_frequency x
    yaw_inertia`` (N m s/rad, :attr:`root_damping`), is applied by the physics as damping of the
    root's three rotational degrees of freedom, which MuJoCo's implicit integrators integrate at
    every physics step, instead of as a torque held for a control step; the controller's root
    torque gives the rest of the PD. Held for a 30 Hz control step, damping that stiff goes
    unstable (docs/imitator.md, "Implicit yaw damping"). The environments' physics gets it whenever
    this is on; rollouts count it in the residual torque."""

    @property
    def root_damping(self) -> float:
        """N m s/rad on each of the root's rotational degrees of freedom that the physics applies
        (0 without ``implicit_yaw_damping``)."""
        if not self.implicit_yaw_damping:
            return 0.0
        return 2.0 * (2.0 * math.pi * self.orientation_frequency) * self.yaw_inertia

    def __post_init__(self):
        if not 0.0 <= self.leg_support <= 1.0:
            raise InputError("config.imitator.controller", f"leg_support must be in [0, 1], got {self.leg_support}")
        if self.orientation_feedforward not in ORIENTATION_FEEDFORWARDS:
            raise InputError("config.imitator.controller",
                             f"orientation_feedforward {self.orientation_feedforward!r} is not one of "
                             f"{', '.join(ORIENTATION_FEEDFORWARDS)}")
        if self.pivot_friction < 0:
            raise InputError("config.imitator.controller", f"pivot_friction must be >= 0, got {self.pivot_friction}")
        if self.pivot_rate <= 0:
            raise InputError("config.imitator.controller", f"pivot_rate must be > 0 (rad/s), got {self.pivot_rate}")
        if self.support_point not in ("ankle", "sole"):
            raise InputError("config.imitator.controller",
                             f"support_point {self.support_point!r} is not one of ankle, sole")


@dataclass(frozen=True)
class ImitatorConfig:
    """The imitator's simulation and task (the PPO trainer has its own section)."""

    humanoid: HumanoidConfig = field(default_factory=HumanoidConfig)
    """The simulated humanoid and its physics."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """Stepping, actions and observations."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    """Reward terms."""
    termination: TerminationConfig = field(default_factory=TerminationConfig)
    """Early termination."""
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    """Round-0 random root paths."""
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    """The no-learning controller: what behaviour cloning imitates, what ``env.base_controller``
    adds to the policy's action, and the baseline the learned policy is compared with."""

    def validate(self, source: str = "config.imitator") -> None:
        if self.reward.residual_force_of not in RESIDUAL_FORCE_OF:
            raise InputError(source, f"reward.residual_force_of {self.reward.residual_force_of!r} is not one of "
                                     f"{', '.join(RESIDUAL_FORCE_OF)}")
        if self.termination.rule not in TERMINATION_RULES:
            raise InputError(source, f"termination.rule {self.termination.rule!r} is not one of "
                                     f"{', '.join(TERMINATION_RULES)}")
        dt = self.humanoid.timestep * self.env.substeps
        if abs(dt * self.env.control_fps - 1.0) > 1e-6:
            raise InputError(source, f"substeps x timestep = {dt:.6g} s, but control_fps "
                                     f"{self.env.control_fps:g} needs {1 / self.env.control_fps:.6g} s")
        if self.env.substeps < 1:
            raise InputError(source, "env.substeps must be at least 1")
        if not self.env.start_on_floor >= 0:
            raise InputError(source, f"env.start_on_floor must be zero or positive (m), got {self.env.start_on_floor!r}")


