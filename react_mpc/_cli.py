"""What the command-line front ends share: ``--version``, one-line errors, progress.

Library functions report progress through a plain ``progress(done, total)`` callback and
know nothing of terminals; the front ends pass a :class:`Progress`, which draws a tqdm bar
on a terminal and writes a plain line at every tenth of the work otherwise (a CI log or
a file then shows the run advancing without a line per step).
"""

from __future__ import annotations

import argparse
import logging
import sys
from typing import NoReturn, TextIO

from . import __version__

#: Exit status for bad input, as argparse uses for bad flags.
USAGE_ERROR = 2


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (exit status 2), like :func:`fail`'s:
    an unknown flag or a value of the wrong type names itself without the usage block."""

    def error(self, message: str) -> NoReturn:
        fail(self, f"{message} (see --help)")


def guard_pipe(main):
    """Run a command's ``main`` so that a closed pipe (``... | head``) ends it quietly:
    the reader has what it wanted, and a traceback would be noise."""
    import functools
    import os

    @functools.wraps(main)
    def guarded(*args, **kwargs):
        try:
            return main(*args, **kwargs)
        except BrokenPipeError:
            devnull = os.open(os.devnull, os.O_WRONLY)  # no second error when Python flushes stdout at exit
            os.dup2(devnull, sys.stdout.fileno())
            return 1

    return guarded


def add_version(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")


def add_verbose(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="log more: -v what the runs report (info), -vv every non-ok plan (debug)")


def configure_logging(verbosity: int) -> None:
    """The library logs through ``logging`` (``react_mpc.*`` loggers); a command shows its
    warnings, and with ``-v`` / ``-vv`` its info and debug records, on standard error."""
    level = {0: logging.WARNING, 1: logging.INFO}.get(verbosity, logging.DEBUG)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    logger = logging.getLogger("react_mpc")
    logger.handlers[:] = [handler]
    logger.setLevel(level)


def fail(parser: argparse.ArgumentParser, message: str) -> NoReturn:
    """Exit with status 2 and one line ``prog: error: message`` (no usage block, no traceback)."""
    parser.exit(USAGE_ERROR, f"{parser.prog}: error: {' '.join(str(message).split())}\n")


class Progress:
    """A progress display for ``done`` of ``total`` units of work.

    Call it as ``progress(done, total)`` (the callback form the library takes), or use
    :meth:`advance` and :meth:`note`. ``quiet`` shows nothing.
    """

    def __init__(self, description: str, total: int | None = None, *, unit: str = "steps", quiet: bool = False,
                 stream: TextIO | None = None):
        self.description, self.total, self.unit, self.quiet = description, total, unit, quiet
        self.stream = sys.stderr if stream is None else stream
        self.done = 0
        self._bar = None
        self._reported_tenth = 0  # the first line at a tenth done; a note says when work starts
        if not quiet and self.stream.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=description, unit=f" {unit}", file=self.stream, leave=True,
                             dynamic_ncols=True)

    def __call__(self, done: int, total: int | None = None) -> None:
        if total is not None and total != self.total:
            self.total = total
            if self._bar is not None:
                self._bar.total = total
                self._bar.refresh()
        self.advance(done - self.done)

    def advance(self, n: int = 1) -> None:
        self.done += n
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.update(n)
            return
        if self.total:
            tenth = min(10, 10 * self.done // self.total)
            if tenth > self._reported_tenth:
                self._reported_tenth = tenth
                self._line(f"{self.done}/{self.total} {self.unit} ({100 * self.done // self.total} %)")

    def note(self, text: str) -> None:
        """A line about what is being done now (a stage of the work)."""
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.set_postfix_str(text)
        else:
            self._line(text)

    def _line(self, text: str) -> None:
        print(f"[{self.description}] {text}", file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
