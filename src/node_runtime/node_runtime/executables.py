"""``ros2z run PACKAGE EXECUTABLE [ARGS...]``: start an installed executable as ``ros2 run``
does, for machines without ROS 2.

The lookup is ros2run's: a package's prefix is the first ``AMENT_PREFIX_PATH`` entry that
holds the ament index marker ``share/ament_index/resource_index/packages/<package>``
(``colcon build`` makes one per package under ``install/<package>/``); its executables are
the executable files under ``<prefix>/lib/<package>/``. After the ament prefixes comes this
Python environment's own prefix (``sys.prefix``), where ``tools/bootstrap.sh`` puts the
workspace's console scripts (``.venv/lib/<package>/``): there a package is one with that
directory or a marker. The executable replaces this process (``exec``), so signals reach it
and its exit status is the command's.
"""

from __future__ import annotations

import difflib
import importlib.metadata
import os
import shlex
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

from .error_lines import EXIT_FAILURE, EXIT_USAGE, print_error

__all__ = ["MARKER_DIR", "PackageNotFound", "executables", "main", "package_names",
           "package_prefix", "prefixes"]

PROG = "ros2z run"
MARKER_DIR = Path("share", "ament_index", "resource_index", "packages")
USAGE = "usage: ros2z run [-h] [--prefix CMD] PACKAGE EXECUTABLE [ARGS ...]"


class PackageNotFound(LookupError):
    """No prefix holds the package."""


def prefixes(env: Mapping[str, str] | None = None) -> list[Path]:
    """Where packages are looked for, in order: ``AMENT_PREFIX_PATH``, then ``sys.prefix``."""
    env = os.environ if env is None else env
    found = [Path(p) for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [*found, Path(sys.prefix)]


def _env_prefix_packages(prefix: Path) -> set[str]:
    lib = prefix / "lib"
    names = {p.name for p in lib.iterdir() if p.is_dir() and not p.name.startswith(
        ("python", "."))} if lib.is_dir() else set()
    return names | _markers(prefix)


def _markers(prefix: Path) -> set[str]:
    index = prefix / MARKER_DIR
    return {p.name for p in index.iterdir() if p.is_file()} if index.is_dir() else set()


def package_names(env: Mapping[str, str] | None = None) -> set[str]:
    """Every package some prefix holds."""
    *ament, own = prefixes(env)
    return {name for prefix in ament for name in _markers(prefix)} | \
        _env_prefix_packages(own)


def package_prefix(package: str, env: Mapping[str, str] | None = None) -> Path:
    """The prefix of ``package`` (PackageNotFound when none holds it)."""
    *ament, own = prefixes(env)
    for prefix in ament:
        if (prefix / MARKER_DIR / package).is_file():
            return prefix
    if package in _env_prefix_packages(own):
        return own
    raise PackageNotFound(package)


def executables(package: str, env: Mapping[str, str] | None = None) -> list[Path]:
    """The executable files under ``<prefix>/lib/<package>/`` (sorted; hidden directories
    skipped), as ros2run lists them."""
    base = package_prefix(package, env) / "lib" / package
    found: list[Path] = []
    for dirpath, dirnames, filenames in os.walk(base):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for filename in sorted(filenames):
            path = Path(dirpath, filename)
            if path.is_file() and os.access(path, os.X_OK):
                found.append(path)
    return found


def _closest(word: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=3, cutoff=0.5)
    return f"; did you mean {' or '.join(close)}?" if close else ""


def _not_found(package: str, env: Mapping[str, str] | None) -> str:
    text = f"Package '{package}' not found"
    try:
        importlib.metadata.distribution(package)
    except importlib.metadata.PackageNotFoundError:
        pass
    else:
        return (f"{text}: it is installed in this Python environment but has no executables "
                f"(nothing in {Path(sys.prefix, 'lib', package)})")
    searched = ", ".join(str(p) for p in prefixes(env))
    return f"{text} (searched {searched}){_closest(package, sorted(package_names(env)))}"


def _listing(env: Mapping[str, str] | None, only: str | None = None) -> str:
    lines = []
    for package in [only] if only else sorted(package_names(env)):
        names = [p.name for p in executables(package, env)]
        lines.append(f"  {package}: {' '.join(names) if names else '(no executables)'}")
    return "\n".join(lines)


def _help(env: Mapping[str, str] | None, package: str | None) -> str:
    where = f"Executables of package '{package}':" if package else \
        "Packages and their executables:"
    return "\n".join([
        USAGE, "",
        "Start PACKAGE's EXECUTABLE as `ros2 run` does, with ARGS (e.g. --ros-args -p "
        "name:=value) passed unchanged; it replaces this process, so signals and the exit "
        "status are its own.", "",
        "options:",
        "  -h, --help    show this help and the executables, and exit",
        "  --prefix CMD  a command to put before the executable, e.g. --prefix 'gdb -ex run "
        "--args'", "",
        f"Packages are looked up in AMENT_PREFIX_PATH, then in {sys.prefix}.",
        where, _listing(env, package)])


def main(argv: Sequence[str], env: Mapping[str, str] | None = None) -> int:
    """``ros2z run`` with ``argv`` (what follows ``run``); returns only on an error or for
    ``--help`` (a found executable replaces the process)."""
    args = list(argv)
    prefix: list[str] = []
    wants_help = False
    while args and args[0].startswith("-"):
        flag = args.pop(0)
        if flag in ("-h", "--help"):
            wants_help = True
        elif flag == "--prefix" or flag.startswith("--prefix="):
            text = flag.split("=", 1)[1] if "=" in flag else (args.pop(0) if args else None)
            if not text:
                print_error(PROG, f"error: --prefix needs a command, e.g. --prefix 'gdb -ex "
                            f"run --args' ({USAGE})")
                return EXIT_USAGE
            prefix = shlex.split(text)
        else:
            print_error(PROG, f"error: unknown option {flag!r} before PACKAGE (expected -h "
                        f"or --prefix; options of the executable go after it) ({USAGE})")
            return EXIT_USAGE
    package = args.pop(0) if args else None
    if args and args[0] in ("-h", "--help"):  # `ros2z run PKG --help`: PKG's executables
        wants_help = True
    if package is not None:
        try:
            package_prefix(package, env)
        except PackageNotFound:
            print_error(PROG, _not_found(package, env))
            return EXIT_FAILURE
    if wants_help:
        print(_help(env, package))
        return 0
    if package is None:
        print_error(PROG, f"error: PACKAGE and EXECUTABLE are required ({USAGE}; "
                    f"`ros2z run --help` lists them)")
        return EXIT_USAGE
    names = [p.name for p in executables(package, env)]
    if not args:
        print_error(PROG, f"error: EXECUTABLE is required; executables of package "
                    f"'{package}': {', '.join(names) or '(none)'}")
        return EXIT_USAGE
    executable, rest = args[0], args[1:]
    paths = [p for p in executables(package, env) if p.name == executable]
    if not paths:
        print_error(PROG, f"No executable found: '{executable}' in package '{package}'"
                    f"{_closest(executable, names)} (executables: {', '.join(names) or 'none'})")
        return EXIT_FAILURE
    if len(paths) > 1:
        print_error(PROG, f"Multiple executables found: {', '.join(str(p) for p in paths)}")
        return EXIT_FAILURE
    command = [*prefix, str(paths[0]), *rest]
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        os.execvp(command[0], command)
    except OSError as exc:
        print_error(PROG, f"cannot start {command[0]}: {exc.strerror or exc}")
        return EXIT_FAILURE
    return EXIT_FAILURE  # not reached: exec replaced the process
