"""The ``fpik`` command line: ``main(argv)`` and the error-to-exit-code policy.

Each subcommand lives in its own module here and exposes ``register(subparsers)``, which adds
its parser and sets ``handler`` (a function ``(args) -> int``), and an integer ``ORDER`` for its
place in ``fpik --help``; modules are discovered, so adding a command touches no other file.

Exit codes: 0 success; 1 the run finished but failed its goal (e.g. an unreachable trajectory;
outputs are still written); 2 bad input (one line on stderr, no traceback). An exception the
library did not turn into an FpikError (an unwrapped OSError, MemoryError or a defect) is also
one line and exit code 2; ``FPIK_TRACEBACK=1`` re-raises a defect with its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import pkgutil
import re
import sys
import warnings
from collections.abc import Sequence

from fpik_pin.exceptions import FpikError


def command_modules() -> list[str]:
    """The subcommand modules of this package, in ``ORDER``."""
    names = [m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_")]
    modules = [importlib.import_module(f"{__name__}.{n}") for n in names]
    modules = [m for m in modules if hasattr(m, "register")]
    return [
        m.__name__ for m in sorted(modules, key=lambda m: (getattr(m, "ORDER", 100), m.__name__))
    ]


EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2


#: What argparse takes for a value, not an option, although it starts with "-": a negative
#: number, also a comma list (``--position -0.4,0.1,0.5``) or in e-notation, which argparse
#: before Python 3.13 reads as an unknown option ("expected one argument"). No fpik option is
#: a dash followed by a digit.
_NEGATIVE_VALUE = re.compile(r"^-\.?\d")


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit code 2."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_VALUE

    def error(self, message: str) -> None:  # type: ignore[override]
        # "error:" as every other bad-input line has it, so one pattern finds them all.
        raise _UsageError(f"{self.prog}: error: {message}")

    def parse_args(self, args=None, namespace=None):  # type: ignore[override]
        """As argparse's, but unknown arguments are named by the subcommand they were given to."""
        parsed, extra = self.parse_known_args(args, namespace)
        if extra:
            command = getattr(parsed, "command", None)
            commands = [a for a in self._actions if isinstance(a, argparse._SubParsersAction)]
            parser = commands[0].choices[command] if commands and command else self
            parser.error(f"unrecognized arguments: {' '.join(extra)}")
        return parsed


class _UsageError(Exception):
    pass


def build_parser() -> argparse.ArgumentParser:
    """The full ``fpik`` parser with every registered subcommand."""
    parser = _Parser(
        prog="fpik",
        description="Adaptive, matrix-inversion-free inverse kinematics (fpik_pin).",
    )
    from fpik_pin import __version__

    parser.add_argument("--version", action="version", version=f"fpik_pin {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in command_modules():
        importlib.import_module(name).register(sub)
    return parser


def add_common(parser: argparse.ArgumentParser) -> None:
    """Options every long-running command shares."""
    parser.add_argument("--quiet", action="store_true", help="no progress bars, no summary")


def say(args: argparse.Namespace, message: str) -> None:
    """Prints a line unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        print(message)


def main(argv: Sequence[str] | None = None) -> int:
    """Runs ``fpik``; returns the exit code (also the console script's)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
    except _UsageError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except SystemExit as exc:  # --help / --version
        return int(exc.code or 0)
    logging.basicConfig(level=logging.WARNING, format="fpik: %(message)s")
    try:
        with warnings.catch_warnings():
            if getattr(args, "quiet", False):
                warnings.simplefilter("ignore")
            return int(args.handler(args))
    except FpikError as exc:
        print(f"fpik {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"fpik {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `fpik robots | head`: the reader left, nothing to report
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:  # a file the library did not wrap: still one line
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"fpik {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemoryError:
        print(f"fpik {args.command}: error: not enough memory for this input", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # a defect an input has found: one line, not a traceback
        if os.environ.get("FPIK_TRACEBACK"):
            raise
        first = (str(exc).splitlines() or [""])[0][:200]
        print(
            f"fpik {args.command}: error: unexpected {type(exc).__name__}: {first} (a defect of "
            "fpik_pin; FPIK_TRACEBACK=1 shows where)",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT


__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_OK", "add_common", "build_parser", "main", "say"]
