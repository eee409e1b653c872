"""The ``microflight`` command line.

Each subcommand lives in its own module ``experiments.cli.<name>`` exposing

* ``HELP``: one line for the subcommand list,
* ``add_arguments(parser)``: its options,
* ``run(args) -> int``: the work, returning the exit status.

Errors a user can fix (bad arguments, unreadable files, infeasible problems) are reported as one
line on stderr with exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from microflight import InvalidInput, MicroflightError

#: Subcommands in the order ``--help`` lists them.
SUBCOMMANDS: tuple[str, ...] = ("trajectory", "compare", "reproduce", "fly", "stability", "sweep",
                               "tune", "cache", "export")


class UserError(InvalidInput):
    """An error in the user's input, reported as one line without a traceback."""


def positive_int(text: str) -> int:
    """``argparse`` type for counts (seeds, samples, workers): a whole number >= 1.

    Parameters
    ----------
    text : str
        The command-line value.
    """
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


#: File types matplotlib writes (a figure path without a suffix becomes ``.png``).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".jpg", ".jpeg", ".eps", ".ps", ".tif",
                   ".tiff", ".webp", ".pgf")


def check_output(path: Path | None, option: str, *, folder: bool = False,
                 suffixes: Sequence[str] | None = None) -> Path | None:
    """Check an output path before any work is done, so no result is lost at the end.

    A file path must not be an existing folder and must end with one of ``suffixes`` (when
    given); a folder path must not be an existing file. The folder (the path itself or the
    file's parent) is created, and a scratch file is written and removed there to prove it is
    writable.

    Parameters
    ----------
    path : pathlib.Path or None
        The output path (``None``: nothing to check).
    option : str
        The option's name, for the message (``"--out"``).
    folder : bool
        ``path`` is a folder (else a file).
    suffixes : sequence of str, optional
        Allowed file suffixes (lower case, with the dot; ``""`` allows none).

    Returns
    -------
    pathlib.Path or None
        ``path``.
    """
    if path is None:
        return None
    path = Path(path)
    if suffixes is not None and not folder and path.suffix.lower() not in suffixes:
        raise UserError(f"{option}: {path} has an unknown file type {path.suffix!r}; use "
                        + ", ".join(suffixes))
    if folder:
        if path.exists() and not path.is_dir():
            raise UserError(f"{option}: {path} is a file, not a folder")
        where = path
    else:
        if path.is_dir():
            raise UserError(f"{option}: {path} is a folder; give a file name inside it")
        where = path.parent
    try:
        where.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=where):
            pass
    except OSError as exc:
        reason = exc.strerror or str(exc)
        if isinstance(exc, (FileExistsError, NotADirectoryError)):
            reason = "a file stands where a folder is needed"
        raise UserError(f"{option}: cannot write {path}: {reason}") from None
    return path


def add_cluster_options(p: argparse.ArgumentParser) -> None:
    """``--scheduler`` and ``--security`` of the subcommands that run on the engine.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The subcommand's parser.
    """
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on an existing Dask cluster, e.g. tls://host:8786 with --security "
                        "(a cluster runs code as you: use only one you trust; see README)")
    p.add_argument("--security", type=Path, default=None, metavar="FILE",
                   help="the TLS certificates of a tls:// --scheduler: a JSON/YAML file of "
                        "ca-file, cert and key paths (default: Dask's distributed.comm.tls "
                        "config)")


@contextlib.contextmanager
def _cluster_config(args: argparse.Namespace):
    """Dask's TLS settings from ``--security FILE`` while the subcommand runs."""
    path = getattr(args, "security", None)
    if path is None:
        yield
        return
    if getattr(args, "scheduler", None) is None:
        raise UserError("--security: only for a --scheduler (the local cluster makes its own "
                        "throw-away certificates)")
    import dask

    from experiments.cluster import read_security_file

    with dask.config.set(read_security_file(path)):
        yield


class _OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (no usage block), exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    import microflight

    parser = _OneLineParser(
        prog="microflight",
        description="Trajectories, simulation, control and stability of insect-scale "
        "flapping-wing robots (Bee++ and RoboBee).",
    )
    parser.add_argument("--version", action="version",
                        version=f"microflight {microflight.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_OneLineParser)
    for name in SUBCOMMANDS:
        module = importlib.import_module(f"experiments.cli.{name}")
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def _user_paths(args: argparse.Namespace) -> list[Path]:
    """Every path-like value the user gave on the command line (Path options and strings)."""
    out = []
    for value in vars(args).values():
        for v in value if isinstance(value, (list, tuple)) else [value]:
            if isinstance(v, Path):
                out.append(v)
            elif isinstance(v, str) and v and ";" not in v:
                out.append(Path(v))
    return out


def _on_user_path(exc: OSError, args: argparse.Namespace) -> bool:
    """Whether ``exc`` is about a path the user gave, a file inside it, or a folder above it."""
    names = [n for n in (exc.filename, exc.filename2) if n is not None]
    if not names:
        return False
    user = [os.path.abspath(p) for p in _user_paths(args)]
    for name in names:
        try:
            f = os.path.abspath(os.fsdecode(name))
        except (TypeError, ValueError):
            continue
        for u in user:
            if f == u or f.startswith(u + os.sep) or u.startswith(f + os.sep):
                return True
    return False


def _os_message(exc: OSError) -> str:
    """``'out/x.json': Not a directory`` -- the path and the reason, no errno noise."""
    name = exc.filename if exc.filename2 is None else f"{exc.filename} -> {exc.filename2}"
    reason = exc.strerror or str(exc)
    if isinstance(exc, FileExistsError) or isinstance(exc, NotADirectoryError):
        reason += " (a file stands where a folder is needed)"
    return f"{os.fsdecode(name)}: {reason}" if name is not None else reason


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``microflight`` console script.

    Exactly :class:`microflight.MicroflightError` (the base of every error the toolkit raises on
    purpose, :class:`UserError` included) and an :class:`OSError` on a path the user gave become
    one line on stderr and exit status 2; Ctrl-C is one line and exit status 130. Any other
    exception is a bug and shows its traceback.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status.
    """
    cmd = "microflight"
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if getattr(args, "_run", None) is None:
            parser.print_help()
            return 0
        cmd = f"microflight {args.command}"
        try:
            with _cluster_config(args):
                return int(args._run(args) or 0)
        except MicroflightError as exc:
            print(f"{cmd}: error: {exc}", file=sys.stderr)
            return 2
        except OSError as exc:
            if not _on_user_path(exc, args):
                raise
            print(f"{cmd}: error: {_os_message(exc)}", file=sys.stderr)
            return 2
    except KeyboardInterrupt:
        print(f"\n{cmd}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `microflight ... | head`: the reader left; not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
