"""The service's routes, one module per family: a pose, a motion, operations (health, metrics, info)."""
