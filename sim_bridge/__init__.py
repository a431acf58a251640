"""sim_bridge: a quadruped in MuJoCo (StarlETH, the default; Go1; any robot folder) with StarlETH's
onboard walking-trot controller (plain Python, no ROS).

Modules: ``robots`` (robot folders: MJCF + robot.yaml), ``robot`` (MJCF loading, named state, leg kinematics), ``gait`` (pattern + speed adaptation),
``command`` (velocity command limits/smoothing), ``footholds`` (the foothold-policy interface, its
state, the IP rule, IP + correction, external footholds, the sample recorder), ``force_distribution``
(the contact-force QP), ``controller`` (the 400 Hz tick: leg state machine, swing, VMC),
``disturbances`` (the impulse definition, the ball), ``cost`` (eq. 9 and the failure test),
``simulation`` (cases, rollouts, results), ``config`` (ROS-style parameter files).

Quick use::

    from sim_bridge import Case, Impulse, rollout
    result = rollout(Case(command=(0.4, 0.0, 0.0), impulse=Impulse(10.0, 5.0, time_s=2.3)))
    result.failed, result.cost
"""
from .controller import ControllerParameters, TrotController
from .cost import CostWeights, FailureCriteria
from .disturbances import IMPULSE_METHOD, BallThrow, Impulse
from .footholds import (FEATURE_NAMES, CorrectedPolicy, DisturbanceGatedPolicy, ExternalPolicy, FootholdPolicy, FootholdRecorder,
                        FootholdState, InvertedPendulumPolicy, EstimatedStateIPPolicy,
                        RandomCorrectionIPPolicy, StanceOffsetPolicy, VelocityTrimPolicy, stance_rule)
from .robot import Robot, load_model, model_path
from .robots import RobotSpec, RobotSpecError, load_robot_spec, shipped_robots
from .simulation import Case, PhysicsVariant, RolloutResult, SimConfig, Simulation, rollout

__all__ = [
    "BallThrow", "Case", "ControllerParameters", "CorrectedPolicy", "DisturbanceGatedPolicy", "CostWeights", "ExternalPolicy",
    "FEATURE_NAMES", "FailureCriteria", "FootholdPolicy", "FootholdRecorder", "FootholdState", "IMPULSE_METHOD",
    "EstimatedStateIPPolicy", "Impulse", "RandomCorrectionIPPolicy", "InvertedPendulumPolicy", "PhysicsVariant", "RolloutResult", "SimConfig",
    "Robot", "RobotSpec", "RobotSpecError", "Simulation", "StanceOffsetPolicy", "VelocityTrimPolicy", "load_robot_spec", "shipped_robots", "stance_rule", "TrotController", "load_model", "model_path", "rollout",
]
