"""What every benchmark shares: its command line, best-of-N timing and a JSON record.

A benchmark is a script run as ``.venv/bin/python benchmarks/NAME.py [options]`` that prints
its figures, each next to a baseline measured in the same run (never against a number from
another day or machine).  Through this module every one of them also takes

``--quick``
    a short run (``make bench`` uses it): smaller problems and fewer repeats, the same code
    paths; its figures only show that the benchmark runs and roughly where it stands;
``--json FILE``
    write what was measured as JSON: the benchmark's name, the options, the machine
    (:func:`machine`) and every figure with its unit and, where it has one, the baseline it is
    a ratio to.

Usage in a benchmark::

    from _harness import Record, best_of, parser

    ap = parser(__doc__)
    args = ap.parse_args()
    record = Record("plant_simulate", args)
    t, _ = best_of(lambda: plant.simulate(...), 3)
    record.figure("flight_s", t, "s", baseline="plain_s")
    record.write()
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

__all__ = ["Figure", "Record", "best_of", "machine", "parser"]


def parser(doc: str | None) -> argparse.ArgumentParser:
    """The benchmark's argument parser, with ``--quick`` and ``--json FILE`` already in it.

    Parameters
    ----------
    doc : str or None
        The benchmark's module docstring; its first line describes the parser, the rest is the
        help's epilog.

    Returns
    -------
    argparse.ArgumentParser
        Add the benchmark's own options to it.
    """
    lines = (doc or "").strip().splitlines()
    ap = argparse.ArgumentParser(description=lines[0] if lines else None,
                                 epilog="\n".join(lines[1:]) or None,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true",
                    help="a short run (make bench): smaller problems, fewer repeats")
    ap.add_argument("--json", type=Path, metavar="FILE",
                    help="also write the figures, their baselines and the machine as JSON")
    return ap


def best_of(func: Callable[[], Any], repeats: int, *,
            clock: Callable[[], float] = time.perf_counter) -> tuple[float, Any]:
    """The shortest wall time of ``repeats`` calls of ``func`` and the last call's result.

    The minimum, not the mean: on a shared machine the other processes only ever add time, so
    the fastest run is the closest to the cost of the code itself.

    Parameters
    ----------
    func : callable
        Called with no arguments.
    repeats : int
        How many times (at least 1).
    clock : callable
        The wall clock, in seconds.

    Returns
    -------
    tuple
        ``(seconds, result)``.
    """
    best, result = float("inf"), None
    for _ in range(max(int(repeats), 1)):
        start = clock()
        result = func()
        best = min(best, clock() - start)
    return best, result


def machine() -> dict[str, Any]:
    """What the figures were measured on: platform, Python, cores, load and library versions.

    Returns
    -------
    dict
        JSON-ready description of this machine at this moment.
    """
    info: dict[str, Any] = {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor() or None,
        "python": sys.version.split()[0],
        "cpu_count": os.cpu_count(),
        "usable_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }
    for name in ("numpy", "scipy", "casadi"):
        module = sys.modules.get(name)
        info[name] = getattr(module, "__version__", None) if module is not None else None
    return info


@dataclass(frozen=True)
class Figure:
    """One measured figure.

    Attributes
    ----------
    name : str
        What it is, e.g. ``"bee_step_us"``.
    value : float
        The number.
    unit : str
        Its unit, e.g. ``"s"``, ``"us"``, ``"MB"``, ``"x"``.
    baseline : str or None
        The name of the figure, measured in the same run, that this one is compared with.
    ratio : float or None
        ``value / baseline's value`` (None without a baseline).
    """

    name: str
    value: float
    unit: str
    baseline: str | None = None
    ratio: float | None = None


class Record:
    """The figures of one benchmark run, written as JSON at the end with ``--json``.

    Parameters
    ----------
    benchmark : str
        The benchmark's name (its file name without ``.py``).
    args : argparse.Namespace
        The parsed options (of :func:`parser`): ``json`` says where to write, the rest is kept
        as the run's options.
    """

    def __init__(self, benchmark: str, args: argparse.Namespace) -> None:
        self.benchmark = benchmark
        self.args = args
        self.figures: dict[str, Figure] = {}
        #: Further JSON-ready results (tables of rows) written with the figures.
        self.data: dict[str, Any] = {}

    def figure(self, name: str, value: float, unit: str, *, baseline: str | None = None) -> float:
        """Record a figure (the benchmark prints it its own way).

        Parameters
        ----------
        name : str
            Its name, unique in the run.
        value : float
            The number.
        unit : str
            Its unit.
        baseline : str, optional
            A figure recorded before in this run that this one is a ratio to.

        Returns
        -------
        float
            ``value / baseline`` with a baseline, else ``value``.
        """
        ratio = None
        if baseline is not None:
            ratio = float(value) / self.figures[baseline].value
        self.figures[name] = Figure(name, float(value), unit, baseline, ratio)
        return float(value) if ratio is None else ratio

    def to_dict(self) -> dict[str, Any]:
        """The run as JSON-ready data.

        Returns
        -------
        dict
            ``{"benchmark", "options", "machine", "figures"}`` and the entries of :attr:`data`.
        """
        options = {k: (str(v) if isinstance(v, Path) else v)
                   for k, v in vars(self.args).items() if k != "json"}
        return {"benchmark": self.benchmark, "options": options, "machine": machine(),
                "figures": [asdict(f) for f in self.figures.values()], **self.data}

    def write(self) -> None:
        """Write :meth:`to_dict` to the ``--json`` file, if one was given."""
        path = getattr(self.args, "json", None)
        if path is not None:
            Path(path).write_text(json.dumps(self.to_dict(), indent=1) + "\n")
