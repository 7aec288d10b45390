"""ngif_train: everything in torch — body kinematics, the synthetic subject, data, model, training."""

__version__ = "0.1.0"
