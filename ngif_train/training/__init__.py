"""Multi-stage Neural-GIF training: config, data, losses, the loop, logs and the `ngif-train` CLI."""
