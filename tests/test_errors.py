"""The one error base: every expected failure is an NgifError, and the CLIs print it as one line."""

import pytest

from ngif_export.parity import ParityError
from ngif_train.cli_errors import run_cli
from ngif_train.errors import DataError, NgifError
from ngif_train.model.checkpoint import CheckpointError
from ngif_train.model.config import ConfigError
from ngif_train.training.trainer import TrainingError

ERRORS = (DataError, ConfigError, CheckpointError, TrainingError, ParityError)


@pytest.mark.parametrize("error", ERRORS, ids=lambda e: e.__name__)
def test_expected_failures_end_as_one_line_and_exit_2(error: type[NgifError], capsys) -> None:
    assert issubclass(error, NgifError)

    def main() -> None:
        raise error("some.file: what is wrong")

    assert run_cli("prog", main) == 2
    assert capsys.readouterr().err == "prog: error: some.file: what is wrong\n"
