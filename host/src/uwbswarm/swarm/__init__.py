"""Acting as one swarm: leader choice, the plan every node follows, the separation watchdog.

Pure functions and classes, no I/O, no clock: times are swarm times passed in.
"""

from uwbswarm.swarm.coordinator import Coordinator, PlanRefusedError, estimates_from
from uwbswarm.swarm.live import LIVE_S, LiveSet, is_live, leader_of
from uwbswarm.swarm.plan import PlanMessage, plan_duration_s, progress
from uwbswarm.swarm.targets import Formation, enu_yaw_rad, formation_targets, shape_for_count
from uwbswarm.swarm.watchdog import predicted_breach

__all__ = [
    "LIVE_S",
    "Coordinator",
    "Formation",
    "LiveSet",
    "PlanMessage",
    "PlanRefusedError",
    "enu_yaw_rad",
    "estimates_from",
    "formation_targets",
    "is_live",
    "leader_of",
    "plan_duration_s",
    "predicted_breach",
    "progress",
    "shape_for_count",
]
