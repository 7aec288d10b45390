"""The error base of ngif: an expected failure, told to the user as one readable line.

Each package raises its own subclass (`DataError` and `UsageError` here, `ConfigError`,
`CheckpointError`, `TrainingError`, the exporter's `ParityError`); the CLIs print the message and
exit 2 (`ngif_train.cli_errors.run_cli`). Any other exception is a bug and keeps its traceback.
"""


class NgifError(Exception):
    """An expected failure; its message is one line that says what is wrong and where."""


class DataError(NgifError):
    """Bad input data. Its message is one line that names the file and the problem."""


class UsageError(NgifError, ValueError):
    """Options that cannot work together or a value out of range (a CLI flag, a motion's name)."""
