"""Entry-point wrapper: expected failures end as one readable line and a non-zero exit code; any
other exception is a bug, and its traceback is kept."""

import sys
from collections.abc import Callable

from ngif_train.errors import NgifError


def run_cli(prog: str, main: Callable[[], int | None]) -> int:
    """Run `main`; an NgifError → `prog: error: …` on stderr and exit 2."""
    try:
        return int(main() or 0)
    except NgifError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; finished files are kept, rerun to continue", file=sys.stderr)
        return 130
