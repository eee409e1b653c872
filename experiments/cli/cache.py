"""``microflight cache``: where the compiled-block cache is, what it holds, clearing, pruning."""

from __future__ import annotations

import argparse

from experiments.cli import UserError

HELP = "Compiled-flight cache: info (location, size, entries), clear, prune [--max-size SIZE]"


def _size(text: str) -> int:
    from plant.cache import parse_size

    try:
        return parse_size(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``microflight cache``.

    Parameters
    ----------
    p
        The subcommand's parser.
    """
    p.add_argument("action", choices=("info", "clear", "prune"),
                   help="info: list the entries; clear: delete them all; prune: delete least "
                        "recently used entries down to --max-size")
    p.add_argument("--max-size", type=_size, default=None, metavar="SIZE",
                   help="prune down to SIZE bytes, e.g. 200M or 1G (default: the cap, "
                        "$MICROFLIGHT_CACHE_MAX_SIZE or 500M)")


def _human(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n} B"  # pragma: no cover


def run(args: argparse.Namespace) -> int:
    """Print the cache's contents, or clear or prune it.

    Parameters
    ----------
    args
        The parsed options.

    Returns
    -------
    int
        The exit status.
    """
    from plant import cache

    if args.max_size is not None and args.action != "prune":
        raise UserError("--max-size applies to 'prune' only")
    if args.action == "clear":
        n = cache.clear()
        print(f"deleted {n} entr{'y' if n == 1 else 'ies'} from {cache.info().location}")
        return 0
    if args.action == "prune":
        n = cache.prune(args.max_size)
        left = cache.info()
        print(f"deleted {n} entr{'y' if n == 1 else 'ies'}; {len(left.entries)} left, "
              f"{_human(left.size)} in {left.location}")
        return 0
    i = cache.info()
    print(f"location   {i.location}")
    if i.problem is not None:
        print(f"NOT USED   {i.location} {i.problem}: another user could plant a library there; "
              f"flights run interpreted until it is yours alone (chmod 700) or "
              f"MICROFLIGHT_CACHE_DIR names a private folder")
    print(f"size       {_human(i.size)} of {_human(i.max_size)} "
          f"({len(i.entries)} entr{'y' if len(i.entries) == 1 else 'ies'})")
    if i.entries:
        rows = [("robot", "controller", "latency", "size", "last used (UTC)", "entry")]
        rows += [(e.robot, e.controller, e.latency, _human(e.size),
                  f"{e.last_used:%Y-%m-%d %H:%M:%S}",
                  e.name + ("" if e.valid else "  (invalid: rebuilt on next use)"))
                 for e in i.entries]
        widths = [max(len(r[k]) for r in rows) for k in range(5)]
        for r in rows:
            print("  " + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=False)) + "  "
                  + r[5])
    return 0
