"""The ``slapsig`` command line.

Each subcommand lives in ``slapsig.commands.<name>`` and provides
``add_arguments(parser)`` and ``run(args) -> int``.  Errors derived from
:class:`~slapsig.errors.SlapsigError`, and bad arguments, are printed as one
``error: ...`` line with exit status 2 (3 for
:class:`~slapsig.errors.ModelError`); ``--debug`` shows the traceback
instead.  SIGTERM (``timeout``, docker, SLURM) ends a run as Ctrl-C does:
nothing partial is left behind, exit status 143.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import signal
import sys
import warnings
from collections.abc import Iterator, Sequence
from typing import NoReturn

from slapsig._version import __version__
from slapsig.errors import ModelError, SlapsigError

__all__ = ["main", "build_parser"]

#: (name, module, one-line help) of every subcommand.
COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("info", "slapsig.commands.info", "summarise a recording: channels, speed, cycles, pressure"),
    ("analyse", "slapsig.commands.analyse", "band-pass, CWT and slap-event detection on a recording"),
    ("simulate", "slapsig.commands.simulate", "run the tribodynamic model for an engine and operating point"),
    ("mobility", "slapsig.commands.mobility", "FRFs and dynamic mass/stiffness/damping from hammer or shaker data"),
    ("score", "slapsig.commands.score", "score detected events against reference events (one-to-one by crank angle)"),
    ("validate", "slapsig.commands.validate", "validate the model against a recording: events, signals, sound, report"),
    ("batch", "slapsig.commands.batch", "validate many recordings on a dask cluster: reports, batch.csv, trends"),
)

EXIT_BAD_INPUT = 2
EXIT_MODEL = 3
EXIT_TERMINATED = 128 + 15


class Parser(argparse.ArgumentParser):
    """An argument parser that reports bad arguments as one ``error: ...`` line
    (exit status 2) instead of the usage text and the error; ``--help``
    still prints the usage."""

    def error(self, message: str) -> NoReturn:
        text = " ".join(message.split())
        self.exit(EXIT_BAD_INPUT, f"error: {self.prog}: {text}; see {self.prog} --help\n")


class Terminated(BaseException):
    """Raised in the main thread on SIGTERM, so that cleanup runs as for Ctrl-C."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise Terminated()


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """Turn SIGTERM into :class:`Terminated` for the duration (main thread only)."""
    try:
        old = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="slapsig",
        description="Piston-slap analysis of engine test-cell recordings, checked against a tribodynamic model.",
    )
    parser.add_argument("--version", action="version", version=f"slapsig {__version__}")
    common = Parser(add_help=False)
    common.add_argument("--debug", action="store_true", help="show tracebacks instead of one error line")
    common.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an existing output that slapsig did not write (only slapsig's own files are added; "
        "the others stay)",
    )
    common.add_argument("--no-progress", action="store_true", help="do not show progress bars")
    common.add_argument("-q", "--quiet", action="store_true", help="hide warnings")
    common.add_argument("-v", "--verbose", action="store_true", help="log each processing step to stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, module, help_ in COMMANDS:
        if importlib.util.find_spec(module) is None:  # command not yet built in this tree
            continue
        mod = importlib.import_module(module)
        p = sub.add_parser(
            name,
            help=help_,
            description=(mod.__doc__ or help_).strip(),
            parents=[common],
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _format_warning(message, category, filename, lineno, line=None) -> str:  # noqa: ANN001
    return f"warning: {message}\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    from slapsig import progress

    progress.set_enabled(False if args.no_progress else None)
    if args.verbose:
        from slapsig.log import set_log_level

        set_log_level("INFO")
    warnings.formatwarning = _format_warning
    if args.quiet:
        warnings.simplefilter("ignore")
    try:
        with _sigterm_raises():
            return int(args._run(args) or 0)
    except ModelError as exc:
        if args.debug:
            raise
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_MODEL
    except SlapsigError as exc:
        if args.debug:
            raise
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("error: interrupted; nothing was written", file=sys.stderr)
        return 130
    except Terminated:
        print("error: terminated (SIGTERM); nothing was written", file=sys.stderr)
        return EXIT_TERMINATED
    except BrokenPipeError:
        # the reader of our stdout went away (e.g. `slapsig info | head`): not an error of ours
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
