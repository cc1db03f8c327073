"""Gymnasium environments, one module per chapter task, registered on import.

- ``locsafe/OutdoorNav-v0``: :class:`.outdoor_nav.OutdoorNavEnv` (Chapter 4a).
- :class:`.search_waypoint.SearchWaypoint`: a wrapper round it (ours) that
  feeds the waypoint of the robot's own search memory in place of the goal.
"""

import gymnasium as gym

from .outdoor_nav import OutdoorNavConfig, OutdoorNavEnv
from .search_waypoint import SearchWaypoint, SearchWaypointConfig

if "locsafe/OutdoorNav-v0" not in gym.registry:
    gym.register(id="locsafe/OutdoorNav-v0", entry_point="locsafe_core.envs.outdoor_nav:OutdoorNavEnv")

__all__ = ["OutdoorNavConfig", "OutdoorNavEnv", "SearchWaypoint", "SearchWaypointConfig"]

from .drone_nav import DroneNavConfig, DroneNavEnv

if "locsafe/DroneNav-v0" not in gym.registry:
    gym.register(id="locsafe/DroneNav-v0", entry_point="locsafe_core.envs.drone_nav:DroneNavEnv")

__all__ += ["DroneNavConfig", "DroneNavEnv"]
if "locsafe/DroneStateNav-v0" not in gym.registry: gym.register(id="locsafe/DroneStateNav-v0", entry_point="locsafe_core.envs.drone_state:DroneStateEnv")
if "locsafe/Tracking-v0" not in gym.registry: gym.register(id="locsafe/Tracking-v0", entry_point="locsafe_core.envs.tracking:TrackingEnv")
if "locsafe/IndoorNav-v0" not in gym.registry: gym.register(id="locsafe/IndoorNav-v0", entry_point="locsafe_core.envs.indoor_nav:IndoorNavEnv")
