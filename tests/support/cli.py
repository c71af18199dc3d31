"""Running the command line in tests and checking its one-line errors."""

from __future__ import annotations

import re

from torsionlab.cli import main

#: A line of a long command's progress on stderr in a log (cli/_progress.py): a task's name,
#: indented for a task's parts, then what it says.
PROGRESS_LINE = re.compile(
    r"^ *(demo|campaign|study|(import|process|record|report|simulate): .*?) (started|done \(|stopped at |\d)"
)


def without_progress(err: str) -> str:
    """stderr without the lines of a command's progress."""
    return "".join(line for line in err.splitlines(True) if not PROGRESS_LINE.match(line))


def run_cli(capsys, *args: str) -> tuple[int, str, str]:
    """Exit code, stdout and stderr of ``torsionlab ARGS``."""
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code: int, err: str, *fragments: str) -> None:
    """Exit code 2 and one line ``error: ...`` holding every fragment, no traceback (the lines
    of the command's progress before it aside)."""
    assert code == 2, err
    lines = without_progress(err).strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
