"""MOOS-style behaviours and the helm that arbitrates them (no Zenoh, no simulator, no files but .bhv text).

    from behaviors import Helm, Blackboard, Domain, parse_bhv, load_helm, write_bhv
    from behaviors import Waypoint, ConstantDepth, LaneRun, ...

See docs/behaviors.md.
"""

from behaviors.avoid import AvoidCollision
from behaviors.behavior import Behavior
from behaviors.bhv import BhvFile, BehaviorSpec, load_helm, parse_bhv, read_bhv_file, registry, write_bhv
from behaviors.blackboard import Blackboard, Contact
from behaviors.calibration_circle import CalibrationCircle
from behaviors.depth import ConstantDepth, GoToDepth, MaxDepth
from behaviors.heading_speed import ConstantHeading, ConstantSpeed
from behaviors.helm import Decision, Helm
from behaviors.lanerun import LaneRun
from behaviors.logic import Condition
from behaviors.loiter import Loiter, StationKeep
from behaviors.modes import ModeSet
from behaviors.objective import Domain, Objective
from behaviors.opregion import OpRegion
from behaviors.rendezvous import Rendezvous
from behaviors.surface import PeriodicSurface
from behaviors.timer import Timer
from behaviors.waypoint import Waypoint

__all__ = ["AvoidCollision", "Behavior", "BehaviorSpec", "BhvFile", "Blackboard", "CalibrationCircle",
           "Condition", "ConstantDepth", "ConstantHeading", "ConstantSpeed", "Contact", "Decision",
           "Domain", "GoToDepth", "Helm", "LaneRun", "Loiter", "MaxDepth", "ModeSet", "Objective",
           "OpRegion", "PeriodicSurface", "Rendezvous", "StationKeep", "Timer", "Waypoint",
           "load_helm", "parse_bhv", "read_bhv_file", "registry", "write_bhv"]
