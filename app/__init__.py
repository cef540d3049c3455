"""graspapp: tactile adaptive grasping experiments, simulated or on the robot."""

__version__ = "0.1.0"
