"""Sphinx extension: pages generated from the code at build time (never pasted).

At ``config-inited`` (before Sphinx looks for the sources) it writes into ``docs/generated/``:

* ``notebooks/*.ipynb`` -- copies of ``notebooks/`` (the stored notebooks have no outputs; myst-nb
  executes the copies through jupyter-cache, so an unchanged notebook is not re-run);
* ``reproduce.mdinc`` -- the ``microflight reproduce`` table (``experiments.run_scenarios``) and
  the ``microflight compare`` figure (``experiments.compare`` + ``figures.plot_compare``);
* ``api.rst`` -- the API reference: autosummary of every package's ``__all__`` and modules;
* ``animations.mdinc`` -- one ``FlightLog.animate`` GIF per robot and controller of the registry.

In quick mode (``MICROFLIGHT_DOCS_QUICK=1``) nothing is flown: the two pages say so instead, so
the docstring/link check of ``make test`` stays fast.
"""

from __future__ import annotations

import filecmp
import logging
import math
import os
import re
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
        f"## The table\n\n{len(results)} scenarios, realistic sensing, the arena's disturbance "
        f"torque; flown while this page was built ({t_rep:.0f} s). Units as in the papers.\n\n"
        + _md_table(rows)
        + f"\n## The controller comparison\n\n`microflight compare` with its defaults "
        f"({n_flights} flights, {t_cmp:.0f} s during this build): RMS and maximum error, "
        "saturation, effort and crash rate against the peak reference acceleration of each "
        "path family; the vertical lines mark where a pair degrades and breaks down.\n\n"
        "```{image} /generated/compare.png\n:alt: compare figure\n:width: 100%\n```\n\n"
        "```text\n" + result.table() + "\n```\n"
    )


def _animations_page(quick: bool) -> str:
    if quick:
        return ("```{note}\nQuick build (`MICROFLIGHT_DOCS_QUICK=1`): no flight was animated. "
                "`make docs` draws one animation per robot and controller here.\n```\n")
    import plant
    from experiments.lab import disturbances
    from experiments.registry import (
        controller,
        controller_names,
        make_controller,
        make_robot,
        robot_names,
    )
    from experiments.registry import robot as robot_entry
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
            flight.animate(OUT / f"{stem}.gif", fps=10, speed=1.0, robot=rb, dpi=90)
            e = 100 * flight.rms_position_error()
            parts.append(
                f"## {robot_entry(rname).display_name} with the {controller(cname).display_name}"
                f" controller\n\nInfinity path (Bena et al. 2022, eq. 21), realistic sensing, the "
                f"arena's disturbance torque, seed 0; RMS error x/y/z {e[0]:.2f} / {e[1]:.2f} / "
                f"{e[2]:.2f} cm"
                + (f"; **crashed**: {flight.crash_reason}" if flight.crashed else "")
                + f".\n\n```{{image}} /generated/{stem}.gif\n"
                f":alt: {rname} flying with {cname}\n```\n"
            )
    return "\n".join(parts)


PACKAGES = ("microflight", "trajgen", "plant", "controllers", "experiments")

_API_HEAD = """API reference
=============

Every public name of the packages, generated from the numpydoc docstrings: first each package's
``__all__`` (what its ``__init__`` re-exports), then every public module inside it (no leading
underscore). A name added to a package's ``__all__`` or a new public module appears
here by itself.
"""


def _kind(obj) -> str:
    import inspect

    if inspect.ismodule(obj):
        return "module"
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if callable(obj):
        return "function"
    return "data"


def _api_page() -> str:
    """``generated/api.rst``: autosummary lists of each package's ``__all__`` and modules."""
    import importlib
    import pkgutil

    titles = {"class": "Classes", "exception": "Exceptions", "function": "Functions",
              "data": "Constants and data"}
    out = [_API_HEAD]
    for pkg_name in PACKAGES:
        pkg = importlib.import_module(pkg_name)
        out.append(f"\n``{pkg_name}``\n{'-' * (len(pkg_name) + 4)}\n\n.. automodule:: {pkg_name}"
                   f"\n   :no-members:\n\n.. currentmodule:: {pkg_name}\n")
        groups: dict[str, list[str]] = {k: [] for k in titles}
        modules = set()
        for name in getattr(pkg, "__all__", ()):
            if name.startswith("__"):
                continue
            obj = getattr(pkg, name)
            kind = _kind(obj)
            if _documented_by_other_package(obj, pkg_name):
                continue  # e.g. trajgen.InfeasibleError is microflight.InfeasibleError: one page
            if kind == "module":
                modules.add(obj.__name__)  # its real name: re-exported modules live elsewhere
            else:
                groups[kind].append(name)
        for info in pkgutil.walk_packages(pkg.__path__, pkg_name + "."):
            parts = info.name.split(".")
            if any(part.startswith("_") for part in parts):
                continue
            parent = importlib.import_module(".".join(parts[:-1]))
            shadow = getattr(parent, parts[-1], None)
            if shadow is not None and _kind(shadow) != "module":
                # a function re-exported under the module's name hides the module (one page
                # name for both): list the module's other public names with the package's
                module = importlib.import_module(info.name)
                for name in getattr(module, "__all__", ()):
                    obj = getattr(module, name)
                    if not _reexported(obj) and _kind(obj) != "module":
                        groups[_kind(obj)].append(f"{parts[-1]}.{name}")
                continue
            modules.add(info.name)
        top = sorted(modules)  # every public module gets its page (packages' __all__ filter less)
        for kind, title in titles.items():
            if groups[kind]:
                template = "\n   :template: autosummary/class.rst" if kind in (
                    "class", "exception") else ""
                out.append(f"\n.. rubric:: {title}\n\n.. autosummary::\n   :toctree: api"
                           f"{template}\n\n" + "".join(f"   {n}\n" for n in groups[kind]))
        if top:
            out.append("\n.. rubric:: Modules\n\n.. autosummary::\n   :toctree: api\n\n"
                       + "".join(f"   {m[len(pkg_name) + 1:]}\n" for m in top))
    return "".join(out)


def _reexported(obj) -> bool:
    """Whether ``obj`` is in the ``__all__`` of its top-level package (documented there)."""
    import sys

    module = getattr(obj, "__module__", None) or ""
    pkg = sys.modules.get(module.split(".")[0])
    name = getattr(obj, "__name__", None)
    return (pkg is not None and module != pkg.__name__ and name in getattr(pkg, "__all__", ())
            and getattr(pkg, name, None) is obj)


def _documented_by_other_package(obj, pkg_name: str) -> bool:
    """Whether ``obj`` is another top-level package's re-export, documented on its page there
    (two pages would describe one object under one canonical name: a duplicate warning)."""
    module = getattr(obj, "__module__", None) or ""
    return module.split(".")[0] != pkg_name and _reexported(obj)


def skip_reexported(app, what, name, obj, skip, options):
    """``autodoc-skip-member``: a module page leaves out what its package page documents."""
    if _reexported(obj):
        return True
    return None


_MISSING = object()


def _lookup(dotted: str):
    """``(obj, parent, attr)`` for a dotted name; ``obj`` is ``_MISSING`` where none exists.

    A dataclass field without a default (not a class attribute) counts as existing: ``obj`` is
    ``None`` with its class as ``parent``.
    """
    import dataclasses
    import importlib
    import inspect

    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        parent, attr = None, None
        for attr in parts[i:]:
            parent = obj
            try:
                obj = getattr(obj, attr)
            except AttributeError:
                if inspect.isclass(parent) and dataclasses.is_dataclass(parent) and \
                        attr in {f.name for f in dataclasses.fields(parent)} and \
                        attr == parts[-1]:
                    return None, parent, attr
                return _MISSING, None, None
        return obj, parent, attr
    return _MISSING, None, None


def _documented_names(obj) -> list[str]:
    """Where ``obj`` may be documented: its package re-export, then its defining module."""
    import inspect
    import sys

    if inspect.ismodule(obj):
        return [obj.__name__]
    names = []
    module, qual = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if module and qual:
        pkg = sys.modules.get(module.split(".")[0])
        head, _, rest = qual.partition(".")
        if pkg is not None and head in getattr(pkg, "__all__", ()) and \
                getattr(pkg, head, None) is (obj if not rest else getattr(pkg, head, None)):
            names.append(f"{pkg.__name__}.{qual}")
        names.append(f"{module}.{qual}")
    return names


def resolve_python_name(app, env, node, contnode):
    """``missing-reference``: find a Python name where it is documented, under another path.

    Docstrings name things as their module sees them (``allocate_times`` inside
    ``trajgen.timing``, ``controllers.cascaded.gains.default_gains``), while the API pages document
    re-exported names once, under the package (``trajgen.allocate_times``). The name is looked up
    as a real Python object from the referring module and class; if that object is documented
    under any of its names, the reference goes there; failing that, to the one documented name
    ending in ``.target`` nearest to the referring module. A name that is no object, an object not
    documented anywhere, or an ambiguous short name stays broken (and fails the ``-W`` build).
    """
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip(".~")
    module, cls = node.get("py:module"), node.get("py:class")
    candidates = [target]
    if module:
        if cls:
            candidates.insert(0, f"{module}.{cls}.{target}")
        candidates.insert(1 if cls else 0, f"{module}.{target}")
    source = str(node.source or getattr(node.parent, "source", "") or "")
    m = re.search(r"docstring of ([\w.]+)", source)
    if m:  # the module (and class) that wrote the docstring: it names things as it sees them
        parts = m.group(1).split(".")
        candidates += [".".join(parts[:i] + [target]) for i in range(len(parts), 0, -1)]
    if module:  # names a module sees from its parent packages
        parts = module.split(".")
        candidates += [".".join(parts[:i] + [target]) for i in range(len(parts) - 1, 0, -1)]
    domain = env.get_domain("py")
    ref = _resolve_via_objects(app, env, node, contnode, domain, candidates)
    if ref is None:
        ref = _resolve_by_suffix(app, env, node, contnode, domain, target, module or "")
    return ref


def _xref(app, env, node, contnode, domain, name):
    new = node.deepcopy()
    new["reftarget"] = name
    ref = domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"], name, new,
                              contnode)
    if ref is None:
        found = domain.resolve_any_xref(env, node["refdoc"], app.builder, name, new, contnode)
        ref = found[0][1] if found else None
    return ref


def _resolve_by_suffix(app, env, node, contnode, domain, target, module):
    """The documented name ending in ``.target`` nearest to the referring module, if unique."""
    ends = [n for n, entry in domain.objects.items()
            if n.endswith("." + target) and not getattr(entry, "aliased", False)]
    objs = {n: _lookup(n)[0] for n in ends}
    if not ends:
        return None

    def shared(name: str) -> int:
        n = 0
        for a, b in zip(name.split("."), module.split("."), strict=False):
            if a != b:
                break
            n += 1
        return n

    best = max(shared(n) for n in ends)
    nearest = [n for n in ends if shared(n) == best]
    if len({id(objs[n]) for n in nearest}) != 1:
        return None  # ambiguous: leave it broken, the docstring must say which
    return _xref(app, env, node, contnode, domain, nearest[0])


def _resolve_via_objects(app, env, node, contnode, domain, candidates):
    import inspect

    for cand in candidates:
        obj, parent, attr = _lookup(cand)
        if obj is _MISSING:
            continue
        names = _documented_names(obj) if (inspect.ismodule(obj) or inspect.isclass(obj)
                                            or callable(obj)) else []
        if inspect.isclass(parent) and not names:  # an attribute or field: its class's page
            names = [f"{n}.{attr}" for n in _documented_names(parent)] + \
                _documented_names(parent)
        elif inspect.ismodule(parent) and not names:  # a module constant
            names = [f"{parent.__name__}.{attr}"]
        for name in names:
            if name in domain.objects and name != node["reftarget"]:
                ref = _xref(app, env, node, contnode, domain, name)
                if ref is not None:
                    return ref
        if names and all(any(p.startswith("_") for p in n.split(".")) for n in names):
            return contnode  # it exists, in a private module: plain text, nothing to link to
    return None


def generate(app, config) -> None:
    """``config-inited`` hook: write the generated pages (see the module docstring)."""
    quick = bool(config.microflight_docs_quick)
    OUT.mkdir(parents=True, exist_ok=True)
    _copy_notebooks()
    _write(OUT / "api.rst", _api_page())
    for name, page in (("reproduce.mdinc", _reproduce_page),
                       ("animations.mdinc", _animations_page)):
        # quick mode keeps what a full build wrote (it only needs the page to exist)
        if not (quick and (OUT / name).exists()):
            _write(OUT / name, page(quick))
    # The notebook kernels started from here on must show their figures inline: an inherited
    # MPLBACKEND=Agg (the Makefile exports it) would hide every figure of every notebook.
    os.environ["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"


def setup(app):
    app.add_config_value("microflight_docs_quick", False, "env")
    app.connect("config-inited", generate)
    app.connect("autodoc-skip-member", skip_reexported)
    app.connect("missing-reference", resolve_python_name)  # before Sphinx looks for source files
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
