"""Single precision all the way: C text of any CasADi-generated code rewritten for ``float``.

CasADi's ``casadi_real`` option types every real as ``float``, but the generated text still
calls the ``double`` functions of ``<math.h>`` (``sqrt``, ``sin``, ``fmin`` ...) and writes its
constants as ``double`` literals (``1.``, ``5.0000000000000001e-04``), so each operation is
promoted to double and converted back: on a single-precision FPU (a Cortex-M4F) every one becomes
a software routine (``__aeabi_f2d``, ``sqrt``, ``__aeabi_d2f``).  :func:`single_precision`
rewrites the text token by token -- whatever function or solver CasADi generated, no function
name of the controller is special-cased:

* every call of a C99 ``<math.h>`` function becomes its ``f`` form (``sqrt(`` -> ``sqrtf(``);
* every floating literal gets the ``f`` suffix (``5.0e-04`` -> ``5.0e-04f``).  One that
  overflows ``float`` is refused (a gain that single precision cannot carry), instead of
  compiling to inf; a nonzero one below the smallest normal float (the models' ``1e-300``
  "tiny positive" guards, ``fmax(x, 1e-300)``) becomes that smallest normal, ``FLT_MIN``, so
  it stays a tiny nonzero guard instead of flushing to 0;
* the type ``double`` becomes ``float`` and the ``DBL_`` limits of ``<float.h>`` their ``FLT_``
  counterparts;

comments, string and character literals are left as they are.
"""

from __future__ import annotations

import re

import numpy as np

from microflight import InvalidInput

#: The real functions of C99 <math.h> (7.12) that have a ``float`` counterpart named ``<f>f``.
MATH_FUNCTIONS = (
    "acos asin atan atan2 cos sin tan acosh asinh atanh cosh sinh tanh exp exp2 expm1 frexp "
    "ilogb ldexp log log10 log1p log2 logb modf scalbn scalbln cbrt fabs hypot pow sqrt erf "
    "erfc lgamma tgamma ceil floor nearbyint rint lrint llrint round lround llround trunc fmod "
    "remainder remquo copysign nan nextafter nexttoward fdim fmax fmin fma").split()

_FLOAT_LITERAL = (r"(?:\d+\.\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?|\d+[eE][-+]?\d+)"
                  r"[lL]?")
_TOKEN = re.compile(
    r"(?P<skip>\"(?:\\.|[^\"\\\n])*\"|'(?:\\.|[^'\\\n])*'|/\*.*?\*/|//[^\n]*)"
    rf"|(?<![\w.])(?P<lit>{_FLOAT_LITERAL})(?![\w.])"
    rf"|\b(?P<fn>{'|'.join(MATH_FUNCTIONS)})(?=\s*\()"
    r"|\b(?P<double>double)\b"
    r"|\bDBL_(?P<limit>[A-Z_0-9]+)\b", re.S)


_FLT_MAX = float(np.finfo(np.float32).max)
_FLT_MIN = float(np.finfo(np.float32).tiny)


def _float_literal(text: str) -> str:
    digits = text.rstrip("lL")
    value = float(digits)
    with np.errstate(over="ignore"):
        single = np.float32(value)
    if not np.isfinite(single):
        raise InvalidInput(f"the constant {digits} of the exported code exceeds the range of "
                           f"single precision (float: at most {_FLT_MAX:.7g} in magnitude); a "
                           "gain or parameter that float cannot carry -- export in double or "
                           "rescale it")
    if value != 0.0 and value < _FLT_MIN:  # C literals carry no sign
        return f"{_FLT_MIN:.9e}f"
    return digits + "f"


def _replace(m: re.Match) -> str:
    if m.group("skip") is not None:
        return m.group("skip")
    if m.group("lit") is not None:
        return _float_literal(m.group("lit"))
    if m.group("fn") is not None:
        return m.group("fn") + "f"
    if m.group("double") is not None:
        return "float"
    return "FLT_" + m.group("limit")


def single_precision(c_text: str) -> str:
    """``c_text`` with every ``double`` function, literal, type and limit made ``float``.

    Parameters
    ----------
    c_text : str
        C source (CasADi-generated code or a wrapper around it) whose reals are ``float``.

    Returns
    -------
    str
        The same code computing in single precision only: no implicit promotion to
        ``double`` is left for the compiler to insert.
    """
    return _TOKEN.sub(_replace, c_text)
