"""The MPC step as C: CasADi's generated code of :meth:`ModelPredictive.step_function`, which
calls the DAQP library for its QP -- what it links, said exactly.

``controllers.export_c`` writes *self-contained* C (``<math.h>`` and ``<string.h>`` only, for
the embedded targets) and refuses the MPC: its step calls a QP solver.  With ``solver="daqp"``
CasADi generates the call into DAQP (``#include <daqp/api.h>``, ``daqp_solve``), a C library
that CasADi's wheel ships as headers (``casadi/include/daqp``) and a static library
(``casadi/libdaqpstat.a``, built for the host only); with ``solver="qrqp"`` CasADi generates its
own active-set solver into the file, which still includes ``<stdio.h>``/``<stdarg.h>`` for its
(silenced) printing.  :func:`export_step_c` writes the step's C file, a ``Makefile`` that links
DAQP from the CasADi installation it was generated with, and ``LINKS.txt`` stating the library,
its paths and the CasADi version; :func:`load_step` compiles it into a shared library and loads
it as a ``casadi.external`` (the tests check it against the CasADi step; the benchmark times
it).  CasADi 3.8's generated DAQP call aborts on a failed solve whatever ``error_on_fail`` says;
the file is written with that return removed (:func:`plant._compiled.solver_source_fix`), so the
C step falls back like the CasADi one.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca

from microflight import CompileError, InvalidInput
from plant import _compiled

__all__ = ["export_step_c", "load_step", "links"]


def links(solver: str) -> dict:
    """What the generated step of a ``solver`` MPC links, with the paths of this installation.

    Parameters
    ----------
    solver : str
        ``"daqp"`` or ``"qrqp"``.

    Returns
    -------
    dict
        ``library``, ``include``, ``static_library`` (``None`` for ``qrqp``: nothing beyond the
        C library and ``-lm``), ``casadi_version``.
    """
    root = Path(ca.__file__).parent
    if solver == "daqp":
        return {"library": "DAQP (dual active-set QP solver, shipped with CasADi)",
                "include": str(root / "include"), "static_library": str(root / "libdaqpstat.a"),
                "casadi_version": ca.__version__}
    return {"library": "none (CasADi's qrqp generated into the file; needs <stdio.h>)",
            "include": None, "static_library": None, "casadi_version": ca.__version__}


def export_step_c(controller, directory, *, name: str = "mpc_step") -> dict:
    """Write the MPC's step as C with its build files.

    ``NAME.c``/``NAME.h`` define ``NAME`` with CasADi's calling convention (``NAME_work``
    gives the work sizes), inputs ``xc, y, r`` and outputs ``xc_next, u`` of
    :meth:`ModelPredictive.step_function`.

    Parameters
    ----------
    controller : ModelPredictive
        The controller (its weights are baked into the file).
    directory : str or Path
        Output folder (created).
    name : str
        C identifier of the step.

    Returns
    -------
    dict
        ``source``, ``makefile``, ``links`` (paths) and the :func:`links` entries.
    """
    if not name.isidentifier():
        raise InvalidInput(f"name: a C identifier, got {name!r}")
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    f = controller.step_function()
    args = f.sx_in()
    g = ca.Function(name, args, f.call(args), f.name_in(), f.name_out())
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": True})
    cg.add(g)
    cg.generate(str(out) + "/")  # NAME.c and NAME.h
    src = _compiled.solver_source_fix((out / f"{name}.c").read_text())
    (out / f"{name}.c").write_text(src)
    info = links(controller.solver)
    flags = _compiled.solver_flags(src)
    (out / "Makefile").write_text(
        f"# Links: {info['library']} (CasADi {info['casadi_version']})\n"
        f"CFLAGS ?= -O2 -fPIC\nSOLVER = {' '.join(flags)}\n\n"
        f"lib{name}.so: {name}.c\n\t$(CC) $(CFLAGS) -shared -o $@ $< $(SOLVER) -lm\n")
    (out / "LINKS.txt").write_text(
        "\n".join(f"{k}: {v}" for k, v in info.items()) + "\n")
    return {"source": out / f"{name}.c", "makefile": out / "Makefile",
            "links": out / "LINKS.txt", **info}


def load_step(controller, directory, *, name: str = "mpc_step",
              extra_flags: tuple[str, ...] = ()) -> ca.Function:
    """:func:`export_step_c`, compiled with the host compiler and loaded.

    Parameters
    ----------
    controller : ModelPredictive
        The controller.
    directory : str or Path
        Build folder.
    name : str
        C identifier of the step.
    extra_flags : tuple of str
        Further compiler flags.

    Returns
    -------
    casadi.Function
        ``casadi.external`` of the compiled step, ``(xc, y, r) -> (xc_next, u)``.

    Raises
    ------
    CompileError
        No compiler, or the build failed.
    """
    info = export_step_c(controller, directory, name=name)
    src = Path(info["source"])
    lib = src.parent / f"lib{name}.so"
    cc = _compiled._compiler()
    proc = _compiled._run([cc, *_compiled.CFLAGS, *extra_flags, "-o", str(lib), str(src),
                           *_compiled.solver_flags(src.read_text()), "-lm"],
                          f"compiling {src.name}")
    if proc.returncode != 0 or not lib.exists():
        raise CompileError(f"compiling {src.name} failed:\n{proc.stderr[-2000:]}")
    return ca.external(name, str(lib))
