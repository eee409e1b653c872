"""The signal layouts of :mod:`plant.signals`, index by index, for the exported ``NAME.json``.

Indices come from the slice and index constants of :mod:`plant.signals` (``MEAS_POS``,
``REF_YAW``, ...); this module only adds what those constants do not carry: a quantity name, its
unit and how its components are called.  Every index of every layout must be described exactly
once, which :func:`signal_layout` checks, so a new constant in :mod:`plant.signals` without a
description here fails loudly instead of exporting a wrong layout.
"""

from __future__ import annotations

from plant import signals as sg

_XYZ = ("x", "y", "z")
_BODY = ("1", "2", "3")
_QUAT = ("w", "x", "y", "z")

#: Constant of plant.signals -> (quantity, unit, component suffixes or None for a scalar).
DESCRIPTIONS: dict[str, tuple[str, str, tuple[str, ...] | None]] = {
    "MEAS_POS": ("position", "m", _XYZ),
    "MEAS_VEL": ("velocity", "m/s", _XYZ),
    "MEAS_ACC": ("acceleration", "m/s^2", _XYZ),
    "MEAS_QUAT": ("quaternion", "1", _QUAT),
    "MEAS_OMEGA": ("angular_velocity", "rad/s", _BODY),
    "CMD_THRUST": ("thrust", "N", None),
    "CMD_TORQUE": ("torque", "N m", _BODY),
    "REF_POS": ("position_d", "m", _XYZ),
    "REF_VEL": ("velocity_d", "m/s", _XYZ),
    "REF_ACC": ("acceleration_d", "m/s^2", _XYZ),
    "REF_JERK": ("jerk_d", "m/s^3", _XYZ),
    "REF_SNAP": ("snap_d", "m/s^4", _XYZ),
    "REF_YAW": ("yaw_d", "rad", None),
    "REF_YAW_RATE": ("yaw_rate_d", "rad/s", None),
    "REF_YAW_ACC": ("yaw_acceleration_d", "rad/s^2", None),
    "REF_POINTING": ("pointing", "1", None),
    "REF_POINT": ("pointing_target", "m", _XYZ),
}

#: Layout name -> (prefix of its constants in plant.signals, its dimension constant).
LAYOUTS = {"measurement": ("MEAS_", "MEAS_DIM"), "reference": ("REF_", "REF_DIM"),
           "command": ("CMD_", "CMD_DIM")}


def _indices(value) -> list[int]:
    if isinstance(value, slice):
        return list(range(*value.indices(10**6)))
    return [int(value)]


def signal_layout(layout: str) -> list[dict]:
    """Every index of a :mod:`plant.signals` layout with its name and unit.

    Parameters
    ----------
    layout : str
        ``"measurement"``, ``"reference"`` or ``"command"``.

    Returns
    -------
    list of dict
        ``{"index", "name", "unit", "signal"}`` in index order; ``signal`` is the
        :mod:`plant.signals` constant the index belongs to.
    """
    prefix, dim_name = LAYOUTS[layout]
    dim = getattr(sg, dim_name)
    rows: dict[int, dict] = {}
    for const in dir(sg):
        if not const.startswith(prefix) or const == dim_name:
            continue
        value = getattr(sg, const)
        if not isinstance(value, slice | int):
            continue
        if const not in DESCRIPTIONS:
            raise KeyError(f"plant.signals.{const} has no description in {__name__}")
        quantity, unit, parts = DESCRIPTIONS[const]
        idx = _indices(value)
        if (parts is None) != (len(idx) == 1 and not isinstance(value, slice)) or (
                parts is not None and len(parts) != len(idx)):
            raise KeyError(f"plant.signals.{const} has {len(idx)} entries; its description "
                           f"names {parts}")
        for k, i in enumerate(idx):
            if i in rows:
                raise KeyError(f"index {i} of the {layout} is both {rows[i]['signal']} and "
                               f"{const}")
            name = quantity if parts is None else f"{quantity}_{parts[k]}"
            rows[i] = {"index": i, "name": name, "unit": unit, "signal": const}
    if sorted(rows) != list(range(dim)):
        raise KeyError(f"the {layout} layout covers indices {sorted(rows)}, not 0..{dim - 1}")
    return [rows[i] for i in range(dim)]
