"""Reading and writing :class:`~trajgen.polynomial.PiecewisePolynomial` trajectories.

The bodies of ``PiecewisePolynomial.to_dict``, ``from_dict``, ``save`` and ``load`` (documented
there): a ``.json`` file holds the plain-data form (shortest round-trip float repr, exact), a
``.npz`` file the arrays; both carry the format tag :data:`FORMAT`, and a file of another
format or version is refused.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from microflight import InvalidInput
from microflight.inputs import MAX_DATA_BYTES, parse_json, read_text

#: Format tag written into every trajectory file (and ``to_dict``'s ``"format"``).
FORMAT = "microflight.PiecewisePolynomial/1"


def check_format(fmt: object) -> None:
    """Refuse a trajectory file of another format or version than :data:`FORMAT`."""
    if fmt != FORMAT:
        raise InvalidInput(f"format: {fmt!r} is not a trajectory format this version reads "
                               f"(it reads {FORMAT!r}); write the file again with this version")


def to_dict(traj) -> dict:
    """Plain-data form of ``traj`` (lists of floats)."""
    return {
        "format": FORMAT,
        "times": traj.times.tolist(),
        "coefficients": traj.coefficients.tolist(),
    }


def from_dict(cls, data: dict):
    """A ``cls`` from what :func:`to_dict` returned (no ``format``: version 1)."""
    if not isinstance(data, dict) or "times" not in data or "coefficients" not in data:
        raise InvalidInput("data: expected a dict with 'times' and 'coefficients'")
    check_format(data.get("format", FORMAT))
    return cls(np.asarray(data["times"], float), np.asarray(data["coefficients"], float))


def save(traj, path: str | Path) -> Path:
    """Write ``traj`` to ``path`` (``.json`` or ``.npz``); returns the path."""
    p = Path(path)
    if p.suffix == ".json":
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(traj.to_dict()))
    elif p.suffix == ".npz":
        p.parent.mkdir(parents=True, exist_ok=True)
        np.savez(p, format=np.array(FORMAT), times=traj.times, coefficients=traj.coefficients)
    else:
        raise InvalidInput(f"path: unknown suffix {p.suffix!r}; use .json or .npz")
    return p


def load(cls, path: str | Path):
    """A ``cls`` read from a file :func:`save` wrote."""
    p = Path(path)
    if p.suffix == ".json":
        what = f"path: {p}"
        return cls.from_dict(parse_json(read_text(p, what, max_bytes=MAX_DATA_BYTES), what))
    if p.suffix == ".npz":
        with np.load(p) as z:
            check_format(str(z["format"]) if "format" in z.files else FORMAT)
            return cls(z["times"], z["coefficients"])
    raise InvalidInput(f"path: unknown suffix {p.suffix!r}; use .json or .npz")
