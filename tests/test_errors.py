"""The one error base: every expected failure is an NgifError, and the CLIs print it as one line."""

import subprocess
import sys

import pytest

from ngif_export.parity import ParityError
from ngif_train.cli_errors import run_cli
from ngif_train.errors import DataError, NgifError, UsageError
from ngif_train.model.checkpoint import CheckpointError
from ngif_train.model.config import ConfigError
from ngif_train.training.trainer import TrainingError

ERRORS = (DataError, UsageError, ConfigError, CheckpointError, TrainingError, ParityError)


@pytest.mark.parametrize("error", ERRORS, ids=lambda e: e.__name__)
def test_expected_failures_end_as_one_line_and_exit_2(error: type[NgifError], capsys) -> None:
    assert issubclass(error, NgifError)

    def main() -> None:
        raise error("some.file: what is wrong")

    assert run_cli("prog", main) == 2
    assert capsys.readouterr().err == "prog: error: some.file: what is wrong\n"


@pytest.mark.parametrize("bug", [ValueError, OSError, KeyError], ids=lambda e: e.__name__)
def test_any_other_exception_is_a_bug_and_keeps_its_traceback(bug: type[Exception], capsys) -> None:
    """A ValueError from deep inside (say, a shape mismatch) is not a user error: it propagates, so
    the console script prints its traceback and exits 1."""

    def main() -> None:
        raise bug("shapes (3,) and (4,) not aligned")

    with pytest.raises(bug, match="not aligned"):
        run_cli("prog", main)
    assert capsys.readouterr().err == ""


def test_a_bug_in_a_console_script_prints_its_traceback() -> None:
    code = "from ngif_train.cli_errors import run_cli; run_cli('prog', lambda: int('x'))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert "Traceback" in r.stderr and "ValueError: invalid literal" in r.stderr
    assert "prog: error" not in r.stderr
