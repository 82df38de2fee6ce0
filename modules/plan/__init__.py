"""Planning through the exploration archive: shortest paths and waypoint following."""

from agrl.modules.plan.archive_planner import ArchivePlanner
from agrl.modules.plan.teacher import WaypointTeacher
from agrl.modules.plan.waypoints import (
    GuidedCollectionPolicy,
    WaypointFollower,
    WaypointGoals,
    waypoint_at,
)

__all__ = [
    "ArchivePlanner",
    "GuidedCollectionPolicy",
    "WaypointFollower",
    "WaypointGoals",
    "WaypointTeacher",
    "waypoint_at",
]
