"""Every command answers a user's mistake in one line and exit status 2, never a traceback;
anything else is a bug with its traceback.

Each test runs the real ``microflight`` command in a subprocess (``python -m experiments.cli``)
where it can, and checks the exit status, that stderr has no traceback, and the message.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest
from _cli import (
    _env,
    cli,
    one_line_error,
)

import microflight


def test_version():
    proc = cli("--version")
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"microflight {microflight.__version__}"


@pytest.mark.integration
def test_ctrl_c_is_one_line_exit_130_at_once(tmp_path):
    """M1: Ctrl-C in a multi-process `reproduce` stops at once (workers ended, not awaited)."""
    # stderr to a file, and wait for the process itself: a C compiler started by a worker for a
    # first-time build may hold an inherited pipe open after the command has returned
    log = tmp_path / "stderr.txt"
    with log.open("w") as f:
        p = subprocess.Popen([sys.executable, "-m", "experiments.cli", "reproduce", "--workers",
                              "2"], stdout=subprocess.DEVNULL, stderr=f, cwd=tmp_path,
                             env=_env())
        time.sleep(4.0)
        p.send_signal(signal.SIGINT)
        p.wait(timeout=60)
    err = log.read_text()
    assert p.returncode == 130, err
    assert "Traceback" not in err
    assert [ln for ln in err.splitlines() if ln.strip()] == ["microflight reproduce: interrupted"]


def test_other_exceptions_are_bugs_with_a_traceback(monkeypatch, capsys):
    """Only MicroflightError is a user's error; a library bug must show as one."""
    import experiments.cli.fly as fly
    from experiments.cli import main

    def boom(args):
        raise ValueError("a bug, not the user's fault")

    monkeypatch.setattr(fly, "run", boom)
    with pytest.raises(ValueError, match="a bug"):
        main(["fly", "hover"])


@pytest.mark.integration
@pytest.mark.parametrize("argv, needle", [
    (["trajectory", "--out", "{file}/x.json"], "--out: cannot write"),
    (["trajectory", "--plot", "{file}/x.png"], "--plot: cannot write"),
    (["sweep", "--samples", "2", "--json", "{file}/s.json"], "--json: cannot write"),
    (["reproduce", "--figures", "{file}/figs"], "--figures: cannot write"),
    (["compare", "--quick", "--out", "{file}"], "--out: "),
    (["fly", "hover", "--duration", "0.2", "--plot", "{file}/p.png"], "--plot: cannot write"),
    (["stability", "--plot", "{file}/m.png"], "--plot: cannot write"),
])
def test_output_paths_are_checked_first_in_one_line(argv, needle, tmp_path):
    """M4/M5: an output path under an existing file fails at once, before any flight."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    proc = cli(*[a.replace("{file}", str(blocker)) for a in argv], cwd=tmp_path, timeout=30)
    one_line_error(proc, needle)
    assert proc.stdout == ""  # nothing was computed


@pytest.mark.integration
def test_any_oserror_on_a_users_path_is_one_line(tmp_path):
    """M4: an OSError the checks do not foresee, on a path the user gave (a folder given as
    the waypoint file), is still one line."""
    proc = cli("trajectory", "--waypoints", tmp_path, cwd=tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


@pytest.mark.parametrize("argv", [["trajectory", "--plot", "."], ["fly", "hover", "--plot", "."]])
def test_a_folder_as_an_output_file_is_refused(argv, tmp_path):
    one_line_error(cli(*argv, cwd=tmp_path), "is a folder")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.integration
@pytest.mark.parametrize("argv, needle", [
    (["fly", "yaw-sine", "--controller", "adaptive", "--duration", "0.2"],
     "--controller adaptive: it leaves the yaw angle free"),
    (["sweep", "--family", "yaw_sine", "--controller", "adaptive", "--samples", "1"],
     "--controller adaptive: it leaves the yaw angle free"),
    (["stability", "--plot", "m.png", "--no-linear"], "--plot: the figure shows the margins"),
])
def test_meaningless_requests_are_explained(argv, needle, tmp_path):
    one_line_error(cli(*argv, cwd=tmp_path), needle)
    assert not (tmp_path / "m.png").exists()


def test_long_time_lists_are_abridged():
    from experiments.cli.trajectory import _fmt_times

    text = _fmt_times([float(i) for i in range(1000)])
    assert text.count(",") < 12 and "(992 more)" in text and text.endswith("999]")
