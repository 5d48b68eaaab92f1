"""The person's belief about the robot's reachable workspace (SPEC §3)."""
