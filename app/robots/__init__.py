"""Robots: their configuration, URDF models and kinematics."""
