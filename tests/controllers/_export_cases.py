"""Shared by the export tests: the robot/controller pairs and the relative comparison."""

from __future__ import annotations

import numpy as np

CASES = [("bee++", "cascaded"), ("bee++", "adaptive"), ("robobee", "cascaded"),
         ("robobee", "adaptive")]
IDS = [f"{r}-{c}" for r, c in CASES]


def assert_close(got: np.ndarray, expect: np.ndarray, rel: float = 1e-12) -> None:
    """``|got - expect| <= rel (|expect| + max |expect| of its column)`` everywhere: relative,
    with each signal's own scale as the floor (torques are ~1e-7 N m, thrusts ~1e-3 N)."""
    scale = np.abs(expect) + np.abs(expect).max(axis=0, keepdims=True)
    err = np.abs(got - expect)
    assert np.all(err <= rel * scale), f"max error {err.max():.3g}, scale {scale.max():.3g}"
