"""The input domain the engine accepts: pose, shape and translation magnitudes, grid resolutions."""

import math

POSE_LIMIT = 2 * math.pi  # radians per axis-angle component
BETA_LIMIT = 5.0
TRANSL_LIMIT = 10.0  # metres
MIN_RESOLUTION, MAX_RESOLUTION = 32, 512  # the server's --max-resolution caps further (default 256)
