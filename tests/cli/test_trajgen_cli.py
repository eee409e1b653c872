"""``microflight trajectory``: built-in default, options, and one-line errors."""

from __future__ import annotations

import json

import numpy as np

from experiments.cli import main
from trajgen import PiecewisePolynomial


def test_default_writes_json_and_plot(tmp_path, capsys):
    out, fig = tmp_path / "t.json", tmp_path / "t.png"
    assert main(["trajectory", "--out", str(out), "--plot", str(fig)]) == 0
    traj = PiecewisePolynomial.load(out)
    assert traj.dim == 3 and fig.stat().st_size > 0
    assert "peak speed 0.1 m/s" in capsys.readouterr().out


def test_waypoints_string_times_and_bounds(tmp_path):
    out = tmp_path / "t.npz"
    rc = main(
        [
            "trajectory",
            "--waypoints",
            "0,0,0; 1,0,0; 1,1,0",
            "--times",
            "0,2,4",
            "--bounds",
            "v=0.9",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    traj = PiecewisePolynomial.load(out)
    tt = np.linspace(0, 4, 4001)
    assert np.abs(traj(tt, 1)).max() <= 0.9 * (1 + 1e-6)


def test_waypoints_file_with_times(tmp_path):
    f = tmp_path / "w.json"
    f.write_text(json.dumps({"waypoints": [[0, 0, 0], [1, 1, 1]], "times": [0, 3]}))
    out = tmp_path / "t.json"
    assert main(["trajectory", "--waypoints", str(f), "--order", "jerk", "--out", str(out)]) == 0
    assert PiecewisePolynomial.load(out).degree == 5


def test_bad_input_is_one_line_exit_2(capsys):
    assert main(["trajectory", "--waypoints", "0,0,0; 1,0"]) == 2
    assert "waypoints" in capsys.readouterr().err
    assert main(["trajectory", "--waypoints", "0,0,0; 1,0,0", "--times", "0,0"]) == 2
    assert "times" in capsys.readouterr().err
    assert (
        main(["trajectory", "--waypoints", "0,0,0; 1,0,0; 2,0,0", "--times", "0,1,2",
              "--bounds", "v=0.1"]) == 2
    )
    err = capsys.readouterr().err
    assert "osqp" in err and "the times are fixed" in err  # infeasible with the times given
