"""Helpers of the command-line tests: run ``microflight`` in a subprocess and check its one-line
errors."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("MPLBACKEND", "Agg")
    return env


def cli(*argv, cwd=None, timeout=120) -> subprocess.CompletedProcess:
    """Run ``microflight ARGV`` in a subprocess."""
    return subprocess.run([sys.executable, "-m", "experiments.cli", *map(str, argv)],
                          capture_output=True, text=True, cwd=cwd, env=_env(), timeout=timeout)


def one_line_error(proc: subprocess.CompletedProcess, needle: str, status: int = 2) -> str:
    """Assert a one-line error containing ``needle`` and exit ``status``; return the line."""
    assert proc.returncode == status, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert needle in lines[0], lines[0]
    return lines[0]


def _limit_memory(limit_bytes: int = 3 << 30):
    def apply():
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))
    return apply


def _load(path):
    import trajgen

    return trajgen.PiecewisePolynomial.load(path)


def np_all_le(values, bound) -> bool:
    return all(v <= bound * (1 + 1e-6) for v in values)


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def _fake_compare_result():
    from experiments.compare_result import ComparePoint, CompareResult

    key = ("bee++", "cascaded")
    pts = [ComparePoint("bee++", "cascaded", "infinity", lv, 0.1 * lv, 0.02, 0.03, 0.0, 0.1, 0.0, 1)
           for lv in (1.0, 2.0)]
    from experiments.conditions import FlightConditions

    return CompareResult(points=pts, summaries=[], pairs=[key], skipped=[],
                         families=("infinity",), seeds=(0,), conditions=FlightConditions(),
                         factor=2.0, baselines={key: (0.02, 0.05)},
                         breakdowns={(*key, "infinity"): None},
                         degradations={(*key, "infinity"): None})
