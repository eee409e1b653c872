"""Sphinx extension: pages generated from the code at build time (never pasted).

At ``builder-inited`` (before Sphinx reads any source) it writes into ``docs/generated/``:

* ``notebooks/*.ipynb`` -- copies of ``notebooks/`` (the stored notebooks have no outputs; myst-nb
  executes the copies through jupyter-cache, so an unchanged notebook is not re-run);
* ``reproduce.mdinc`` -- the ``microflight reproduce`` table (``experiments.run_scenarios``) and
  the ``microflight compare`` figure (``experiments.compare`` + ``figures.plot_compare``);
* ``animations.mdinc`` -- one ``FlightLog.animate`` GIF per robot and controller of the registry.

In quick mode (``MICROFLIGHT_DOCS_QUICK=1``) nothing is flown: the two pages say so instead, so
the docstring/link check of ``make test`` stays fast.
"""

from __future__ import annotations

import filecmp
import logging
import math
import shutil
import time
from pathlib import Path

log = logging.getLogger("microflight_docs")

DOCS = Path(__file__).resolve().parent.parent
ROOT = DOCS.parent
OUT = DOCS / "generated"


def _copy_notebooks() -> None:
    dst = OUT / "notebooks"
    dst.mkdir(parents=True, exist_ok=True)
    src = sorted((ROOT / "notebooks").glob("*.ipynb"))
    for p in src:
        q = dst / p.name
        if not q.exists() or not filecmp.cmp(p, q, shallow=False):
            shutil.copyfile(p, q)  # unchanged copies keep their time: Sphinx does not re-read
    for q in dst.glob("*.ipynb"):
        if not (ROOT / "notebooks" / q.name).exists():
            q.unlink()


def _write(path: Path, text: str) -> None:
    """Write only when the text changed (Sphinx re-reads a page whose file is newer)."""
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def _md_table(rows: list[dict]) -> str:
    head = ("scenario", "robot", "controller", "metric", "unit", "ours", "paper")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * 3 + "---|---|--:|--:|"]
    for r in rows:
        ours = "-" if r["ours"] is None else f"{r['ours']:.3g}"
        paper = "-" if r["paper"] is None else f"{r['paper']:.3g}"
        lines.append(f"| `{r['scenario']}` | {r['robot']} | {r['controller']} | {r['metric']} | "
                     f"{r['unit']} | {ours} | {paper} |")
    return "\n".join(lines) + "\n"


def _reproduce_page(quick: bool) -> str:
    if quick:
        return ("```{note}\nQuick build (`MICROFLIGHT_DOCS_QUICK=1`): the flights were not run. "
                "`make docs` generates the table and the figure here.\n```\n")
    from experiments import compare, reproduce_rows, run_scenarios
    from experiments.figures import plot_compare, save

    start = time.perf_counter()
    results = run_scenarios(workers=2)
    rows = reproduce_rows(results)
    t_rep = time.perf_counter() - start
    start = time.perf_counter()
    result = compare(workers=2)
    save(plot_compare(result), OUT / "compare.png")
    t_cmp = time.perf_counter() - start
    n_flights = len(result.summaries)
    log.info("reproduce %.1f s, compare %.1f s", t_rep, t_cmp)
    return (
        f"### The table\n\n{len(results)} scenarios, realistic sensing, the arena's disturbance "
        f"torque; flown while this page was built ({t_rep:.0f} s). Units as in the papers.\n\n"
        + _md_table(rows)
        + f"\n### The controller comparison\n\n`microflight compare` with its defaults "
        f"({n_flights} flights, {t_cmp:.0f} s during this build): RMS error (solid) and crash "
        "rate against the peak reference acceleration of each path family.\n\n"
        "```{image} compare.png\n:alt: compare figure\n:width: 100%\n```\n\n"
        "```text\n" + result.table() + "\n```\n"
    )


def _animations_page(quick: bool) -> str:
    if quick:
        return ("```{note}\nQuick build (`MICROFLIGHT_DOCS_QUICK=1`): no flight was animated. "
                "`make docs` draws one animation per robot and controller here.\n```\n")
    import plant
    from experiments.lab import disturbances
    from experiments.registry import controller, controller_names, make_controller, make_robot
    from experiments.registry import robot as robot_entry
    from experiments.registry import robot_names
    from trajgen import references

    parts = []
    for rname in robot_names():
        for cname in controller_names():
            if not controller(cname).can_fly(rname):
                continue
            rb = make_robot(rname)
            ctrl = make_controller(cname, rb)
            flight = plant.simulate(rb, ctrl, references.infinity(), 2 * math.pi, seed=0,
                                    disturbances=disturbances(rname, "lab"))
            stem = f"flight_{rname}_{cname}".replace("+", "p")
            flight.animate(OUT / f"{stem}.gif", fps=10, speed=1.0, robot=rb, dpi=72)
            e = 100 * flight.rms_position_error()
            parts.append(
                f"### {robot_entry(rname).display_name} with the {controller(cname).display_name}"
                f" controller\n\nInfinity path (Bena et al. 2022, eq. 21), realistic sensing, the "
                f"arena's disturbance torque, seed 0; RMS error x/y/z {e[0]:.2f} / {e[1]:.2f} / "
                f"{e[2]:.2f} cm"
                + (f"; **crashed**: {flight.crash_reason}" if flight.crashed else "")
                + f".\n\n```{{image}} {stem}.gif\n:alt: {rname} flying with {cname}\n```\n"
            )
    return "\n".join(parts)


def generate(app) -> None:
    """``builder-inited`` hook: write the generated pages (see the module docstring)."""
    quick = bool(app.config.microflight_docs_quick)
    OUT.mkdir(parents=True, exist_ok=True)
    _copy_notebooks()
    _write(OUT / "reproduce.mdinc", _reproduce_page(quick))
    _write(OUT / "animations.mdinc", _animations_page(quick))


def setup(app):
    app.add_config_value("microflight_docs_quick", False, "env")
    app.connect("builder-inited", generate)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
