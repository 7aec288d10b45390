"""The Neural-GIF model: encodings, networks, closed-form un-posing, checkpoints and meshing."""
