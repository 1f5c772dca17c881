"""Every protocol emulator and stand-in, so the real drivers talk to something real in tests and
for a user without hardware: the Dynamixel bus (and the leader's physics behind it), the IMUs,
the glove's UDP stream, the xArm controller, UR's RTDE and the Franka stand-in."""
