"""CasADi functions -> self-contained C99 (only ``<math.h>`` and ``<string.h>``).

CasADi's :class:`casadi.CodeGenerator` writes each SX function as a ``static int casadi_fN(arg,
res, iw, w, mem)`` body plus a small CasADi calling API (``step_n_in``, ``step_sparsity_in``,
``step_work``, version queries...).  This module keeps exactly the parts that compute -- the
auxiliary scalar helpers (``casadi_sq``, ``casadi_fmin``, ...) made ``static``, and the function
bodies -- and drops the API, the sparsity tables and the C++ guards, so the file exports no symbol
of its own: the wrapper of :mod:`controllers.export._package` adds the entry points.  Every
``#include`` of the generated code is checked against ``<math.h>`` and ``<string.h>``.
"""

from __future__ import annotations

import dataclasses
import re

import casadi as ca

from microflight import CompileError, InvalidInput

#: Headers the exported code may include (C99 standard library, no I/O, no allocation).
ALLOWED_INCLUDES = ("math.h", "string.h")


@dataclasses.dataclass(frozen=True)
class GeneratedBody:
    """One CasADi function as a static C function.

    Attributes
    ----------
    name : str
        The CasADi function's name (``"step"``).
    symbol : str
        The static C function that evaluates it (``casadi_f0``, a macro renamed to
        ``<prefix>_casadi_f0``).
    sz_arg, sz_res, sz_iw, sz_w : int
        Work-array sizes the body needs (from CasADi's ``_work`` query).
    uses_iw, uses_w : bool
        Whether the body touches its integer / real work array at all.
    """

    name: str
    symbol: str
    sz_arg: int
    sz_res: int
    sz_iw: int
    sz_w: int
    uses_iw: bool
    uses_w: bool


@dataclasses.dataclass(frozen=True)
class GeneratedCode:
    """The computing part of a generated file.

    Attributes
    ----------
    source : str
        C99 text: includes, the ``casadi_real``/``casadi_int`` macros, the static helpers and the
        static function bodies.  No non-static symbol.
    bodies : dict[str, GeneratedBody]
        By CasADi function name.
    includes : tuple[str, ...]
        The headers the generated code includes.
    """

    source: str
    bodies: dict[str, GeneratedBody]
    includes: tuple[str, ...]


_BODY = re.compile(r"/\* (?P<name>\w+):\(.*?\*/\n(?P<body>static int (?P<sym>casadi_f\d+)\("
                   r"const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
                   r"casadi_real\* w, int mem\) \{\n.*?\n\}\n)", re.S)
_WORK = (r"int {name}_work\(.*?\*sz_arg = (\d+);.*?\*sz_res = (\d+);.*?\*sz_iw = (\d+);"
         r".*?\*sz_w = (\d+);")
_AUX_DEF = re.compile(r"^(casadi_real|casadi_int|int|void) (casadi_\w+\()", re.M)


def _section(src: str, start: str, end: str) -> str:
    try:
        i = src.index(start) + len(start)
        return src[i:src.index(end, i)]
    except ValueError:
        raise CompileError(f"CasADi {ca.__version__} generated code of an unexpected shape "
                               f"(no {start!r} ... {end!r} section)") from None


def generate(functions: list[ca.Function], *, prefix: str, precision: str) -> GeneratedCode:
    """C text computing ``functions`` (SX functions with distinct names).

    Parameters
    ----------
    functions : list of casadi.Function
        SX functions (an MX function is expanded).
    prefix : str
        C identifier prefixed to every internal symbol (``<prefix>_casadi_f0``).
    precision : str
        ``"double"`` or ``"float"``: the C type of every real (CasADi's ``casadi_real``).

    Returns
    -------
    GeneratedCode
        The static part of the file and how to call each body.
    """
    opts = {"with_header": False, "main": False, "mex": False, "with_export": False,
            "casadi_real": precision, "casadi_int": "int", "verbose": False}
    cg = ca.CodeGenerator(f"{prefix}_generated.c", opts)
    for f in functions:
        cg.add(f if f.is_a("SXFunction") else f.expand())
    src = cg.dump()
    includes = tuple(re.findall(r"^\s*#\s*include\s*[<\"]([^>\"]+)[>\"]", src, re.M))
    bad = [h for h in includes if h not in ALLOWED_INCLUDES]
    if bad:
        why = ("; the step calls the DAQP QP solver, a library (the MPC: "
               "controllers.mpc.export.export_step_c, or microflight export --link-solver, "
               "writes its step with a Makefile that links DAQP and says so)"
               if "daqp/api.h" in bad else "")
        raise InvalidInput(f"the generated code includes {bad}; only {ALLOWED_INCLUDES} are "
                           f"allowed in exported code{why}")
    macros = _section(src, "/* Add prefix to internal symbols */\n",
                      "\n\n").strip("\n")
    aux = _section(src, macros, "/* Configuration this file was compiled with */")
    aux = _AUX_DEF.sub(r"static \1 \2", aux).strip("\n")
    bodies: dict[str, GeneratedBody] = {}
    texts = []
    for m in _BODY.finditer(src):
        name, sym, body = m.group("name"), m.group("sym"), m.group("body")
        work = re.search(_WORK.format(name=re.escape(name)), src, re.S)
        if work is None:
            raise CompileError(f"no work-size query for {name!r} in the generated code")
        inner = body.split("\n", 1)[1]
        uses_iw = re.search(r"\biw\b", inner) is not None
        uses_w = re.search(r"\bw\b", inner) is not None
        sz = [int(g) for g in work.groups()]
        bodies[name] = GeneratedBody(name, sym, *sz, uses_iw=uses_iw, uses_w=uses_w)
        # The CasADi calling convention passes every work pointer; silence the unused ones so
        # the file builds with -Wall -Wextra -Werror.
        lines = body.split("\n")
        k = 1
        while lines[k].startswith("  casadi_real ") or lines[k].startswith("  casadi_int "):
            k += 1
        unused = [v for v in ("arg", "res", "iw", "w", "mem")
                  if re.search(rf"\b{v}\b", inner) is None]
        lines.insert(k, "  " + " ".join(f"(void){v};" for v in unused))
        texts.append(f"/* {name} */\n" + "\n".join(lines))
    missing = [f.name() for f in functions if f.name() not in bodies]
    if missing:
        raise CompileError(f"no generated body found for {missing}")
    head = "\n".join(f"#include <{h}>" for h in sorted(set(includes) | set(ALLOWED_INCLUDES)))
    source = "\n".join([
        head, "",
        f"#define CASADI_PREFIX(ID) {prefix}_casadi_ ## ID",
        f"#define casadi_real {precision}",
        "#define casadi_int int",
        macros, "", aux, "", "\n\n".join(texts), ""])
    return GeneratedCode(source=source, bodies=bodies, includes=includes)
