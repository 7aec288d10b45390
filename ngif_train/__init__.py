"""ngif_train: everything in torch — body kinematics, the synthetic subject, data, model, training."""

from importlib.metadata import version

__version__ = version("ngif")  # pyproject.toml's [project] version: the one source
