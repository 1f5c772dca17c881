"""Inputs without the leader arm: the keyboard in a terminal and a 3Dconnexion SpaceMouse.

Each is a `CartesianInput` (`acef.teleop.cartesian`): it moves a `PoseTarget` (the EE
target in the robot's base frame, and the gripper) that `CartesianLoop` sends through the same
IK and follower as the leader's. No haptics: the force cue is shown on screen, not felt. Both
also queue episode controls (`EpisodeEvents`) for a recording session.
"""

INPUTS = ("leader", "keyboard", "spacemouse")
