"""Bodies and their kinematics: the SMPL skeleton, forward kinematics, skinning, body models."""
