"""The one error type of the data pipeline: a message naming the file and what is wrong with it."""


class DataError(Exception):
    """Bad input data. Its message is one line that names the file and the problem."""
