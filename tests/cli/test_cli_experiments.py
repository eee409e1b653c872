"""microflight compare / reproduce / fly / sweep end to end on tiny inputs, and their errors."""

from __future__ import annotations

import json

import pytest

from experiments.cli import main


def _run(capsys, *argv):
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse's own errors (bad types, bad choices)
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("command", ["compare", "reproduce", "fly", "sweep"])
def test_every_subcommand_has_help(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    assert "usage: microflight " + command in capsys.readouterr().out


@pytest.mark.integration
def test_reproduce_json_rows(capsys):
    code, out, _ = _run(capsys, "reproduce", "--json", "--quick", "--only", "bena_yaw_sine")
    assert code == 0
    rows = json.loads(out)
    assert rows and all(set(r) == {"scenario", "robot", "controller", "metric", "unit", "ours",
                                   "paper", "calibrated"} for r in rows)
    sine = next(r for r in rows if r["metric"] == "rms_yaw")
    assert sine["paper"] == 7.1 and sine["unit"] == "deg" and sine["ours"] > 0


@pytest.mark.integration
def test_reproduce_table_and_figures(capsys, tmp_path):
    code, out, _ = _run(capsys, "reproduce", "--quick", "--only", "robobee_trajectory_2.0s",
                        "--figures", str(tmp_path))
    assert code == 0
    assert "robobee_trajectory_2.0s" in out and "paper" in out
    assert (tmp_path / "robobee_trajectory_2.0s_path.png").stat().st_size > 0


@pytest.mark.integration
def test_compare_tiny(capsys, tmp_path):
    code, out, _ = _run(capsys, "compare", "--robots", "bee++", "--controllers", "cascaded",
                        "--families", "infinity", "--levels", "infinity=2,6", "--seeds", "1",
                        "--workers", "1", "--out", str(tmp_path))
    assert code == 0
    assert "breaks down at" in out and "degrades at" in out and "infinity" in out
    summary = json.loads((tmp_path / "compare.json").read_text())
    assert len(summary["points"]) == 2 and len(summary["flights"]) == 2
    assert (tmp_path / "compare.png").stat().st_size > 0


@pytest.mark.integration
def test_fly_path_and_plot(capsys, tmp_path):
    plot = tmp_path / "hover.png"
    code, out, _ = _run(capsys, "fly", "hover", "--duration", "1", "--plot", str(plot))
    assert code == 0
    assert "RMS error x/y/z" in out
    assert plot.exists() and (tmp_path / "hover_attitude.png").exists()


@pytest.mark.integration
def test_fly_trajectory_file(capsys, tmp_path):
    from experiments.papers.chirarattananon import min_snap_trajectory

    path = tmp_path / "traj.json"
    min_snap_trajectory(1.5).save(path)
    code, out, _ = _run(capsys, "fly", "--trajectory", str(path), "--robot", "robobee",
                        "--controller", "adaptive")
    assert code == 0 and "RMS error" in out


@pytest.mark.integration
def test_sweep_tiny(capsys, tmp_path):
    out_json = tmp_path / "sweep.json"
    code, out, err = _run(capsys, "sweep", "--family", "infinity", "--level", "1", "--samples",
                          "2", "--vary", "mass=0.05", "--workers", "1", "--json", str(out_json))
    assert code == 0
    assert "crash rate" in out
    assert err == ""  # the progress bar shows on a terminal only; never on stdout
    data = json.loads(out_json.read_text())
    masses = [f["perturbation"]["mass"] for f in data["flights"]]
    assert len(masses) == 2 and all(0.95 <= m <= 1.05 for m in masses)


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["fly"], "exactly one of"),
        (["fly", "nowhere"], "unknown scenario"),
        (["fly", "--trajectory", "/nonexistent.json"], "no such file"),
        (["fly", "hover", "--duration", "-1"], "--duration"),
        (["compare", "--levels", "infinity=fast"], "--levels"),
        (["compare", "--seeds", "0"], "--seeds"),
        (["sweep", "--vary", "wingspan=0.1", "--samples", "1"], "wingspan"),
        (["sweep", "--samples", "0"], "--samples"),
        (["reproduce", "--only", "moon_landing"], "moon_landing"),
    ],
)
def test_bad_arguments_give_one_line_and_status_2(argv, needle, capsys):
    code, _, err = _run(capsys, *argv)
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in err


@pytest.mark.parametrize(
    "argv", [["compare", "--robots", "foo"], ["fly", "--seed", "x"], ["sweep", "--samples"],
             ["reproduce", "--only"], ["reproduce", "--bogus"], ["bogus"],
             ["trajectory", "--degree", "x"], ["stability", "--robot", "nope"]],
)
def test_argparse_errors_are_one_line_too(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and len(err.strip().splitlines()) == 1 and "error:" in err


def test_bad_trajectory_file_is_one_line(capsys, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    code, _, err = _run(capsys, "fly", "--trajectory", str(bad))
    assert code == 2 and len(err.strip().splitlines()) == 1
