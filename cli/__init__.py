"""The ``torsionlab`` command line: parse, call the library, print.

Bad input ends with one line ``error: <what> (<file/field>)`` on stderr and exit
code 2; ``--debug`` (before or after the command) shows the traceback instead.

Modules
-------
run
    ``acquire``, ``import``, ``inspect``, ``view``: run files.
catalog
    ``runs``: the run files of a folder, one row each.
analysis
    ``process``, ``compare``, ``report``: results.
model
    ``modal``, ``simulate``, ``calibrate``: driveline models.
study
    ``study``: a parameter study of a driveline model on a Dask cluster.
demo
    ``demo``: the built-in default end to end (:func:`torsionlab.workflows.run_demo`).
_common
    Root options, checks of option values, shared options, printing.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Annotated

import typer

import torsionlab
from torsionlab._files import command_scope
from torsionlab.cli import analysis, catalog, demo, model, run, study
from torsionlab.cli._common import CommandGroup, Settings, print_line, set_debug
from torsionlab.errors import TorsionlabError

__all__ = ["app", "main"]

app = typer.Typer(
    name="torsionlab",
    cls=CommandGroup,
    help="Torsional vibration of test benches: acquire, process, model, compare, report.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _print_version(value: bool) -> None:
    if value:
        print(f"torsionlab {torsionlab.__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
    debug: Annotated[
        bool,
        typer.Option(
            "--debug",
            callback=set_debug,
            is_eager=True,
            help="Show the traceback of an error (before or after the command).",
        ),
    ] = False,
) -> None:
    """Torsional vibration of powertrain test benches."""


for _commands in (demo, run, catalog, analysis, model, study):
    app.add_typer(_commands.app)


def _error(message: str) -> None:
    """The one line of an error on stderr; the message may quote stored text (names, a
    file's line), so its control characters are escaped and it stays one line."""
    print_line(f"error: {message}", err=True)


def _usage_message(exc: Exception) -> str | None:
    """The one-line message of a command-line usage error, or None for other errors.

    Typer raises its (click-derived) usage errors with ``format_message`` and exit
    code 2; they are recognised by that shape, whichever click Typer bundles.
    """
    if getattr(exc, "exit_code", None) != 2 or not hasattr(exc, "format_message"):
        return None
    ctx = getattr(exc, "ctx", None)
    hint = f" (see 'torsionlab {ctx.info_name} --help')" if ctx is not None and ctx.parent else ""
    return f"{exc.format_message()}{hint}"


class Terminated(BaseException):
    """A SIGTERM, raised in the main thread (a BaseException: no ``except Exception`` keeps
    a command running)."""


@contextmanager
def _terminate_cleanly() -> Iterator[None]:
    """Turn SIGTERM into :class:`Terminated` while a command runs (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminated(signum: int, frame: object) -> None:
        raise Terminated

    previous = signal.signal(signal.SIGTERM, terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``torsionlab`` console script; returns the exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    settings = Settings()  # --debug sets it, wherever it stands
    command = typer.main.get_command(app)
    try:
        # the outputs a command claims stay locked until it ends; a SIGTERM unwinds it like
        # an error, so that its temporary files are removed
        with command_scope(), _terminate_cleanly():
            result = command.main(
                args=args, prog_name="torsionlab", standalone_mode=False, obj=settings
            )
    except Terminated:
        _error("terminated")
        return 143
    except KeyboardInterrupt:
        _error("interrupted")
        return 130
    except typer.Exit as exit_:
        return int(exit_.exit_code)
    except SystemExit as exit_:  # shell completion and its scripts end this way
        code = exit_.code
        return code if isinstance(code, int) else int(code is not None)
    except typer.Abort:
        _error("aborted")
        return 130
    except (TorsionlabError, ValueError, OSError) as exc:
        if settings.debug:
            raise
        _error(str(exc) if isinstance(exc, TorsionlabError) else f"{type(exc).__name__}: {exc}")
        return 2
    except Exception as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":
            return 0  # Typer has printed the help
        usage = _usage_message(exc)
        if usage is not None:
            _error(usage)
            return 2
        if settings.debug:
            raise
        _error(
            f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)"
        )
        return 1
    if result == 130:  # Typer's answer to a Ctrl-C within a command: say so
        _error("interrupted")
    return int(result) if isinstance(result, int) else 0
