"""sdh-control: the controller library for a Schunk Dextrous Hand-style gripper.

Pinocchio, numpy and numba (its fixed-size hot paths are compiled); it never imports pybullet. It consumes measurements (joint positions
and velocities, tactile pad readings) and returns joint torques, so the same code can drive
the simulator in ``sim`` or a real hand. Conventions: ``docs/conventions.md``.
"""

from sdh_control.closing import gentle_close_speed
from sdh_control.computed_torque import (
    ComputedTorque,
    CTGains,
    CTResult,
    ObjectModel,
    grip_internal_force,
)
from sdh_control.config import ControllerConfig
from sdh_control.estimation import MassAdaptation, ObjectEstimate, ObjectEstimator, sphere_centre
from sdh_control.extremum_seeking import ESCParams, ExtremumSeeking, plan_excitation
from sdh_control.grasp import (
    ForceBounds,
    GraspQuality,
    force_bounds,
    gqm_percent,
    gqm_percent_comb,
    grasp_quality,
    in_friction_cone,
    time_above,
)
from sdh_control.grasp_controller import GRASP_MODES, ControllerMode, ControlOutput, GraspController
from sdh_control.grasp_kinematics import GraspKinematics, grasp_kinematics, planar_grasp_matrix
from sdh_control.grasp_pose import GraspPose, grasp_pose
from sdh_control.measurement import Measurement
from sdh_control.model import FINGER_JOINTS, PAD_FRAMES, HandModel, JointLimits, PadPoint
from sdh_control.pad_loss import PadLossWatch
from sdh_control.pick_path import PickAndPlacePath, Shake
from sdh_control.profiles import TrapezoidProfile
from sdh_control.rolling import RollingSlip, sliding_slip
from sdh_control.sequence_config import SequenceConfig
from sdh_control.sequencer import PHASES, Phase, PickSequence, SequenceTick, Status
from sdh_control.tactile import (
    DISTAL_PAD,
    PROXIMAL_PAD,
    PadGeometry,
    PadReading,
    SlipFilter,
    SlipFilterParams,
    read_pad,
)
from sdh_control.trajectory import Hold, PalmSetpoint, PalmTrajectory

__version__ = "0.1.0"

__all__ = [
    "GRASP_MODES",
    "PHASES",
    "ControllerMode",
    "GraspPose",
    "Phase",
    "PickSequence",
    "SequenceConfig",
    "SequenceTick",
    "Status",
    "grasp_pose",
    "gentle_close_speed",
    "DISTAL_PAD",
    "PROXIMAL_PAD",
    "ControllerConfig",
    "ControlOutput",
    "ESCParams",
    "ExtremumSeeking",
    "GraspController",
    "Hold",
    "MassAdaptation",
    "Measurement",
    "ObjectEstimate",
    "ObjectEstimator",
    "PadGeometry",
    "PadReading",
    "PadLossWatch",
    "PalmTrajectory",
    "PalmSetpoint",
    "PickAndPlacePath",
    "Shake",
    "SlipFilter",
    "RollingSlip",
    "sliding_slip",
    "SlipFilterParams",
    "TrapezoidProfile",
    "plan_excitation",
    "read_pad",
    "sphere_centre",
    "FINGER_JOINTS",
    "PAD_FRAMES",
    "CTGains",
    "CTResult",
    "ComputedTorque",
    "ForceBounds",
    "GraspKinematics",
    "GraspQuality",
    "HandModel",
    "JointLimits",
    "ObjectModel",
    "PadPoint",
    "force_bounds",
    "gqm_percent",
    "gqm_percent_comb",
    "grasp_kinematics",
    "grasp_quality",
    "grip_internal_force",
    "in_friction_cone",
    "planar_grasp_matrix",
    "time_above",
]
