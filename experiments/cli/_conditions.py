"""Flight-condition options shared by ``fly`` and ``compare``: ``--latency``, ``--wind``,
``--gains`` (declared here once; each subcommand adds the ones it supports)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

from experiments.cli import UserError


def add_latency(p: argparse.ArgumentParser) -> None:
    """``--latency MS``: the motion-capture latency instead of the robot's own."""
    p.add_argument("--latency", type=float, default=None, metavar="MS",
                   help="motion-capture latency in ms (default: the robot's own; rounded to "
                   "whole capture periods)")


def add_wind(p: argparse.ArgumentParser) -> None:
    """``--wind VX,VY,VZ``: a steady wind with the flapping-wing body drag."""
    p.add_argument("--wind", default=None, metavar="VX,VY,VZ",
                   help="steady wind (m/s, inertial) acting through the stroke-averaged body "
                   "drag of a flapping-wing robot (plant.parameters.FLAPPING_DRAG)")


def add_gains(p: argparse.ArgumentParser) -> None:
    """``--gains FILE``: controller gains from a JSON object."""
    p.add_argument("--gains", type=Path, default=None, metavar="FILE",
                   help="JSON object of the controller's gain fields (BeeCascadedGains: kp, ki, "
                   "kd, kq, kw, ...; SingleLoopGains for the adaptive controller); the others "
                   "keep their designed values")


def latency_seconds(ms: float | None) -> float | None:
    """``--latency`` in s, or a UserError."""
    if ms is None:
        return None
    if not (math.isfinite(ms) and ms >= 0):
        raise UserError(f"--latency: must be a number of ms >= 0, got {ms:g}")
    return ms * 1e-3


def with_latency(robot, ms: float | None):
    """``robot`` with its sensing latency replaced by ``--latency``."""
    lat = latency_seconds(ms)
    if lat is None:
        return robot
    return dataclasses.replace(robot, sensing=dataclasses.replace(robot.sensing, latency=lat))


def wind_vector(text: str | None) -> tuple[float, float, float] | None:
    """``"0.1,0,0"`` -> ``(0.1, 0.0, 0.0)``, or a UserError."""
    if text is None:
        return None
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise UserError(f"--wind: expected VX,VY,VZ in m/s, got {text!r}") from None
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise UserError(f"--wind: expected three finite numbers VX,VY,VZ in m/s, got {text!r}")
    return v


def with_wind(disturbances, wind: tuple[float, float, float] | None):
    """``disturbances`` with the wind added (body drag ``FLAPPING_DRAG``)."""
    if wind is None:
        return disturbances
    from plant.parameters import FLAPPING_DRAG

    return dataclasses.replace(disturbances, wind=wind, drag=FLAPPING_DRAG)


def load_gains(path: Path | None, default):
    """``default`` (a gains dataclass with ``replace``) with the fields of the JSON file."""
    if path is None:
        return None
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise UserError(f"--gains: {path}, line {exc.lineno}: not valid JSON ({exc.msg})") \
            from None
    if not isinstance(data, dict):
        raise UserError(f"--gains: {path} must hold a JSON object of gain fields")
    try:
        return default.replace(**data)
    except (TypeError, ValueError) as exc:
        raise UserError(f"--gains: {path}: {exc}") from None
