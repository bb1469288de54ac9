"""Errors of the command-line entry points as one line on stderr.

Every executable of this package (nodes through :mod:`.execution`, ``ros2z``,
``zenoh_router``) reports a refusal as one line ``PROG: what: why[; fix]`` with a
non-zero exit status, as rcl does for ``ros2 run`` users. This module holds what they
share: flattening a message to one line, zenoh's error texts without their Rust source
locations, and an ``argparse`` parser whose usage errors are one line too.
"""

from __future__ import annotations

import argparse
import re
import sys
from typing import NoReturn

__all__ = ["EXIT_FAILURE", "EXIT_USAGE", "OneLineArgumentParser", "one_line", "print_error",
           "zenoh_error_text"]

EXIT_FAILURE = 1
EXIT_USAGE = 2

# zenoh-python's errors end with " at /root/.cargo/.../file.rs:61." per nested cause.
_RUST_LOCATION = re.compile(r"\s+at\s+\S+\.rs:\d+\.?")


def one_line(text: str) -> str:
    """``text`` with every run of whitespace that holds a line break made one space."""
    return re.sub(r"\s*\n\s*", " ", str(text)).strip()


def zenoh_error_text(exc: BaseException) -> str:
    """A zenoh exception's message, one line, without the Rust source locations."""
    return one_line(_RUST_LOCATION.sub("", str(exc))).rstrip(".")


def print_error(prog: str, text: str) -> None:
    """``PROG: text`` as one line on stderr."""
    print(f"{prog}: {one_line(text)}", file=sys.stderr, flush=True)


class OneLineArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose usage errors are one line on stderr (exit 2):
    ``PROG: error: MESSAGE (usage: ...)`` when the command's shape is wrong (a missing or
    unknown argument), ``PROG: error: MESSAGE; see PROG --help`` when a value is. The
    subparsers made from it are of this class."""

    def error(self, message: str) -> NoReturn:
        if message.startswith(("the following arguments are required",
                               "unrecognized arguments")):
            usage = one_line(self.format_usage().removeprefix("usage:"))
            text = f"error: {message} (usage: {usage})"
        else:
            text = f"error: {message}; see {self.prog} --help"
        print_error(self.prog, text)
        sys.exit(EXIT_USAGE)
