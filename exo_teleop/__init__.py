"""exo_teleop: control software of a 4-DoF Bowden-cable haptic exoskeleton (ROS 2 Jazzy)."""
