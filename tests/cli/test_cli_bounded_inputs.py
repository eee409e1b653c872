"""Files and numbers from the user within bounds: each hostile or careless input is one line.

A waypoint table or a gains file may be anything: a megabyte of ``[``, a number of thousands of
digits, a binary file, ten million rows; limits may put a path's end beyond any clock.  Each is
refused with a :class:`microflight.InvalidInput` (exit status 2 and one line on the command
line) that names the file or the argument, before anything large is built from it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import trajgen
from experiments.cli import main
from experiments.cli.trajectory import BYTES_PER_WAYPOINT, _read_table, _read_table_lines
from microflight import InvalidInput
from microflight.inputs import MAX_JSON_DEPTH, json_depth, parse_json

#: Subcommands that read a gains file, with the arguments that reach the reading.
GAINS_READERS = {
    "fly": ["fly", "hover", "--robot", "robobee", "--controller", "adaptive"],
    "stability": ["stability", "--robot", "robobee"],
    "export": ["export", "--robot", "robobee", "--controller", "adaptive", "--name", "ctl"],
}


def _one_line_error(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("content, words", [
    ("[" * 100_000, ["nested 100000 levels deep", f"at most {MAX_JSON_DEPTH}"]),
    ('{"kq": 1' + "7" * 5000 + "}", ["line 1", "a number of 5001 characters"]),
    ('{"kq": 1,\n "kw": 2,', ["line 2", "not valid JSON"]),
    ("\x00\x01\x02 binary", ["not a text file", "NUL byte at offset 0"]),
    ('{"kq": "\xff"}', None),  # written as latin-1 below: not UTF-8
])
@pytest.mark.parametrize("command", sorted(GAINS_READERS))
def test_gains_files_are_bounded(tmp_path, capsys, command, content, words):
    path = tmp_path / "gains.json"
    if words is None:
        path.write_bytes(content.encode("latin-1"))
        words = ["not a text file", "byte 0xff at offset 8 is not UTF-8"]
    else:
        path.write_text(content)
    argv = [*GAINS_READERS[command], "--gains", str(path)]
    if command == "export":
        argv += ["--out", str(tmp_path / "c")]
    err = _one_line_error(capsys, argv)
    assert f"--gains: {path}" in err
    for w in words:
        assert w in err, err


@pytest.mark.parametrize("name, content, words", [
    ("deep.json", "[" * 100_000, ["nested 100000 levels deep"]),
    ("long.json", "[[0, 0, 0], [1, 1, 1" + "0" * 5000 + "]]", ["a number of 5001 characters"]),
    ("binary.csv", "0,0,0\n1,1,\x001\n", ["not a text file", "NUL byte at offset 10"]),
])
def test_waypoint_files_are_bounded(tmp_path, capsys, name, content, words):
    path = tmp_path / name
    path.write_text(content)
    err = _one_line_error(capsys, ["trajectory", "--waypoints", str(path)])
    assert f"--waypoints: {path}" in err
    for w in words:
        assert w in err, err


def test_saved_trajectory_files_are_bounded(tmp_path):
    path = tmp_path / "t.json"
    path.write_text("[" * 100_000)
    with pytest.raises(InvalidInput, match="nested 100000 levels deep"):
        trajgen.PiecewisePolynomial.load(path)
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00")
    with pytest.raises(InvalidInput, match="not a text file"):
        trajgen.PiecewisePolynomial.load(path)


def test_json_depth_counts_brackets_outside_strings_only():
    text = json.dumps({"a": [[1, "[[[{{"], {"b": ["]]]"]}], "c": "\\"})
    assert json_depth(text) == 4 == _depth_by_recursion(json.loads(text))
    assert json_depth("1.5") == 0
    assert parse_json(text, "x") == json.loads(text)


def _depth_by_recursion(value) -> int:
    if isinstance(value, list):
        return 1 + max((_depth_by_recursion(v) for v in value), default=0)
    if isinstance(value, dict):
        return 1 + max((_depth_by_recursion(v) for v in value.values()), default=0)
    return 0


def test_a_waypoint_file_is_sized_before_it_is_parsed(tmp_path, capsys, monkeypatch):
    """Under a 100 MB limit, 10^5 rows (about 250 MB of trajectory) are refused at once, naming
    the file, the rows and the limit; the same rows under a larger limit are read."""
    rows = 100_000
    path = tmp_path / "long.csv"
    path.write_text("x,y,z\n" + "".join(f"{0.01 * i:.2f},0,0.15\n" for i in range(rows)))
    monkeypatch.setenv("MICROFLIGHT_MEMORY_LIMIT", "100M")

    def no_parsing(*args, **kwargs):
        raise AssertionError("the file was parsed before it was sized")

    with monkeypatch.context() as m:
        m.setattr(np, "loadtxt", no_parsing)
        m.setattr("experiments.cli.trajectory._read_table_lines", no_parsing)
        err = _one_line_error(capsys, ["trajectory", "--waypoints", str(path)])
    need = (rows + 2) * BYTES_PER_WAYPOINT / 1e9
    assert f"holds up to {rows + 2} waypoints" in err and f"{need:.3g} GB" in err, err
    assert "0.1 GB (MICROFLIGHT_MEMORY_LIMIT)" in err, err
    monkeypatch.setenv("MICROFLIGHT_MEMORY_LIMIT", "1G")
    w = _read_table(path)
    assert w.shape == (rows, 3) and w[-1, 0] == pytest.approx(0.01 * (rows - 1))


@pytest.mark.parametrize("text", [
    "# a path\nx, y, z\n0, 0, 0.1  # start\n\n1 2 3\n4,5, 6\n",
    "0 0 0\n1 1 1\n",
    "0,0,0\n1,1\n",  # rows of different lengths: the message names line 2
    "0,0,0\n1,a,1\n",
    "x,y,z\n",
])
def test_table_reader_agrees_with_the_line_reader(tmp_path, text):
    path = tmp_path / "w.csv"
    path.write_text(text)
    try:
        expected = _read_table_lines(path, text.splitlines())
    except InvalidInput as exc:
        with pytest.raises(InvalidInput) as got:
            _read_table(path)
        assert str(got.value) == str(exc)
    else:
        np.testing.assert_array_equal(_read_table(path), expected)


def test_times_are_finite_and_bounded(capsys):
    """A vanishing cruise speed (or acceleration) would write times up to 1e300 s: the limits
    that push the path's end beyond MAX_TIME are named instead."""
    w = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    with pytest.raises(InvalidInput, match=r"^v_max: the path would last until t = 1e\+300 s"):
        trajgen.allocate_times(w, v_max=1e-300)
    with pytest.raises(InvalidInput, match=r"^v_max, a_max: "):
        trajgen.allocate_times(w, v_max=1.0, a_max=1e-300)
    with pytest.raises(InvalidInput, match=r"^total_time: "):
        trajgen.allocate_times(w, total_time=1e8)
    traj = trajgen.min_snap(w, [0.0, 1.0])
    with pytest.raises(InvalidInput, match=r"^j_max: "):
        trajgen.scale_to_limits(traj, j_max=1e-30)
    with pytest.raises(InvalidInput, match=r"^times: times\[1\] = 1e\+08 s lies beyond"):
        trajgen.min_snap(w, [0.0, 1e8])
    assert trajgen.allocate_times(w, v_max=1e-6)[-1] == pytest.approx(1e6)  # within: kept
    err = _one_line_error(capsys, ["trajectory", "--v-max", "1e-300"])
    assert "v_max" in err and "1e+07 s" in err


def test_a_trajectory_file_is_sized_before_it_is_read(tmp_path, capsys, monkeypatch):
    """``fly --trajectory`` refuses a saved trajectory whose parsing would exceed the memory
    limit (7 bytes per byte of JSON), without reading it; under a larger limit it flies."""
    n = 2000
    w = np.zeros((n, 3))
    w[:, 0], w[:, 2] = 1e-4 * np.arange(n), 0.15
    path = tmp_path / "long.json"
    trajgen.min_snap(w, 0.01 * np.arange(n)).save(path)
    size = path.stat().st_size
    monkeypatch.setenv("MICROFLIGHT_MEMORY_LIMIT", str(6 * size))

    def no_reading(*args, **kwargs):
        raise AssertionError("the file was read before it was sized")

    with monkeypatch.context() as m:
        m.setattr(trajgen.PiecewisePolynomial, "load", no_reading)
        err = _one_line_error(capsys, ["fly", "--trajectory", str(path), "--duration", "0.01"])
    assert f"--trajectory: {path}" in err and "MICROFLIGHT_MEMORY_LIMIT" in err, err
    assert f"needs about {7 * size / 1e9:.3g} GB to read" in err, err
    monkeypatch.setenv("MICROFLIGHT_MEMORY_LIMIT", str(8 * size))
    from experiments.cli.fly import _load_trajectory

    assert _load_trajectory(path).times[-1] == pytest.approx(0.01 * (n - 1))


@pytest.mark.parametrize("spec, words", [
    ("[" * 100_000, ["row 1", "(100000 characters) is not a number"]),
    ("0,0,0; 1,1," + "1" * 5000, ["row 2", "(5000 characters) is not a number"]),
])
def test_inline_waypoints_are_bounded(capsys, spec, words):
    """An inline argument too long to be a file name is read as waypoints, and the message
    quotes 40 characters of it, not all of it."""
    err = _one_line_error(capsys, ["trajectory", "--waypoints", spec])
    assert len(err) < 300, err
    for w in words:
        assert w in err, err
