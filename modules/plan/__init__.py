"""Planning through the exploration archive: shortest paths and waypoint following."""

from agrl.modules.plan.archive_planner import ArchivePlanner
from agrl.modules.plan.waypoint_goals import WaypointGoals
from agrl.modules.plan.waypoint_tracker import WaypointTracker

__all__ = [
    "ArchivePlanner",
    "WaypointGoals",
    "WaypointTracker",
]
