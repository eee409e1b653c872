"""The compile cache repairs itself, never hangs, compiles a block once, and can be managed.

Corrupted libraries are loaded in a fresh subprocess: ``dlopen`` of a path a process has already
loaded returns the old mapping, and a regression (a truncated library opened) kills the process
with SIGBUS -- which must fail the test, not the test run.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import plant
from microflight import MicroflightError
from plant import _builds as builds
from plant import _compiled as compiled
from plant import _entries as entries
from plant import cache

pytestmark = pytest.mark.skipif(not compiled.compiler_available(), reason="no C compiler")
ROOT = Path(__file__).resolve().parents[2]
GCC = shutil.which("gcc") or shutil.which("cc")

#: A short compiled flight with a tiny controller (ideal sensing: a small block, fast to compile).
FLIGHT = textwrap.dedent("""
    import sys, warnings
    import numpy as np
    import plant
    from plant import _compiled
    sys.path.insert(0, {tests!r})
    from test_plant_simulator import BEE, HoverController, HoverRef
    ctrl = HoverController(BEE, w_pos={w_pos})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = plant.simulate(BEE, ctrl, HoverRef((0, 0, 0.1)), 0.05, seed=3, sensing={sensing!r},
                             compile={compile})
    np.savez({out!r}, position=log.position, command=log.command,
             controller_state=log.controller_state)
    print("COMPILES", _compiled.COMPILES[0])
    for w in caught:
        print("WARNING", w.message)
""")


def _env(cache_dir: Path, **extra) -> dict:
    env = dict(os.environ, MICROFLIGHT_CACHE_DIR=str(cache_dir), PYTHONPATH=str(ROOT),
               OPENBLAS_NUM_THREADS="1")
    env.update(extra)
    return env


def _fly_in_subprocess(cache_dir: Path, out: Path, w_pos: float = 4.2, compile: object = True,
                       sensing: str = "ideal", **env) -> subprocess.CompletedProcess:
    code = FLIGHT.format(tests=str(ROOT / "tests" / "plant"), w_pos=w_pos, compile=compile,
                         out=str(out), sensing=sensing)
    return subprocess.run([sys.executable, "-c", code], env=_env(cache_dir, **env),
                          capture_output=True, text=True, timeout=300)


def _entries(cache_dir: Path) -> list[str]:
    return sorted(p.stem for p in cache_dir.glob("microflight_*.so"))


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """A clean cold-cache run: the cache directory (one entry) and the flight it gave."""
    d = tmp_path_factory.mktemp("clean")
    proc = _fly_in_subprocess(d / "cache", d / "clean.npz")
    assert proc.returncode == 0, proc.stderr
    assert "COMPILES 1" in proc.stdout and "WARNING" not in proc.stdout
    return d / "cache", dict(np.load(d / "clean.npz"))


def _corrupt(lib: Path, how: str, other: Path | None) -> None:
    data = lib.read_bytes()
    lib.unlink()  # a new file: never truncate a library some process has mapped
    if how == "truncated":
        lib.write_bytes(data[: len(data) // 3])
    elif how == "garbage":
        lib.write_bytes(np.random.default_rng(0).bytes(len(data)))
    elif how == "empty":
        lib.write_bytes(b"")
    elif how == "another block":  # another block's library, with a manifest that matches it
        lib.write_bytes(other.read_bytes())
        manifest = lib.with_suffix(".json")
        meta = json.loads(manifest.read_text())
        meta.update(sha256=entries.sha256_file(lib), size=lib.stat().st_size)
        manifest.write_text(json.dumps(meta))


@pytest.mark.integration
@pytest.mark.parametrize("how", ["truncated", "garbage", "empty", "another block"])
def test_broken_library_is_rebuilt_and_the_flight_is_the_clean_one(clean, tmp_path, how):
    clean_dir, expected = clean
    d = tmp_path / "cache"
    shutil.copytree(clean_dir, d)
    (name,) = _entries(d)
    other = None
    if how == "another block":  # build a second block in a side cache
        proc = _fly_in_subprocess(tmp_path / "side", tmp_path / "side.npz", sensing="realistic")
        assert proc.returncode == 0, proc.stderr
        (other_name,) = _entries(tmp_path / "side")
        other = tmp_path / "side" / f"{other_name}.so"
    _corrupt(d / f"{name}.so", how, other)
    proc = _fly_in_subprocess(d, tmp_path / "again.npz")
    assert proc.returncode == 0, f"exit {proc.returncode}: {proc.stderr[-2000:]}"
    assert "COMPILES 1" in proc.stdout  # rebuilt once
    assert "deleting and rebuilding" in proc.stdout and "interpreted" not in proc.stdout
    again = np.load(tmp_path / "again.npz")
    for key, value in expected.items():
        assert np.array_equal(again[key], value), key
    assert entries.verify(d, name) is None
    # and a third process finds a good library: nothing to compile, nothing to say
    proc = _fly_in_subprocess(d, tmp_path / "third.npz")
    assert "COMPILES 0" in proc.stdout and "WARNING" not in proc.stdout


@pytest.mark.integration
def test_hanging_compiler_is_killed_into_a_warned_fallback(tmp_path):
    """A ``gcc`` that answers ``--version`` but sleeps on a compile: after the timeout it is
    killed, the default flies interpreted with a warning saying why, ``compile=True`` raises."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    pids = tmp_path / "pids"
    fake = bin_dir / "gcc"
    fake.write_text(f'#!/bin/sh\ncase "$1" in --version) exec {GCC} "$@";; esac\n'
                    f'echo $$ >> {pids}\nexec sleep 60\n')
    fake.chmod(0o755)
    env = dict(PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}", MICROFLIGHT_COMPILE_TIMEOUT="1")
    proc = _fly_in_subprocess(tmp_path / "cache", tmp_path / "slow.npz", w_pos=4.7,
                              compile=None, **env)
    assert proc.returncode == 0, proc.stderr
    assert "interpreted (about 10x slower" in proc.stdout and "did not finish within 1 s" in \
        proc.stdout
    assert "COMPILES 0" in proc.stdout
    (pid,) = [int(x) for x in pids.read_text().split()]
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)  # the compiler was killed, not left running
    interpreted = _fly_in_subprocess(tmp_path / "cache2", tmp_path / "interp.npz", w_pos=4.7,
                                     compile=False)
    assert interpreted.returncode == 0
    a, b = np.load(tmp_path / "slow.npz"), np.load(tmp_path / "interp.npz")
    assert np.array_equal(a["position"], b["position"])
    strict = _fly_in_subprocess(tmp_path / "cache", tmp_path / "strict.npz", w_pos=4.7,
                                compile=True, **env)
    assert strict.returncode != 0 and "did not finish within 1 s" in strict.stderr
    assert not list((tmp_path / "cache").glob("microflight_*.so"))
    assert not list((tmp_path / "cache").glob(".build_*"))  # the killed build left nothing


@pytest.mark.integration
def test_four_processes_on_an_empty_cache_compile_once(tmp_path):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    calls = tmp_path / "calls"
    wrapper = bin_dir / "gcc"
    # each compile takes 2 s more, so the four processes surely overlap while one compiles
    wrapper.write_text(f'#!/bin/sh\ncase "$1" in --version) ;; *) echo "$@" >> {calls}; '
                       f'sleep 2;; esac\nexec {GCC} "$@"\n')
    wrapper.chmod(0o755)
    env = _env(tmp_path / "cache", PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    procs = []
    for i in range(4):
        code = FLIGHT.format(tests=str(ROOT / "tests" / "plant"), w_pos=5.3, compile=True,
                             out=str(tmp_path / f"f{i}.npz"), sensing="ideal")
        procs.append(subprocess.Popen([sys.executable, "-c", code], env=env, text=True,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE))
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1][-500:] for o in outs]
    assert len(calls.read_text().splitlines()) == 1
    assert sorted(o[0].count("COMPILES 1") for o in outs) == [0, 0, 0, 1]
    first = np.load(tmp_path / "f0.npz")["position"]
    assert all(np.array_equal(np.load(tmp_path / f"f{i}.npz")["position"], first)
               for i in range(1, 4))


def _tiny(k: float) -> ca.Function:
    x = ca.SX.sym("x", 2)
    return ca.Function(f"tiny{int(k)}", [x], [ca.sin(x) * k])


def test_key_includes_cpu_and_compiler_version(monkeypatch):
    f = _tiny(1.0)
    args = f.sx_in()
    key = compiled._source_key(f, args, "b", GCC)
    monkeypatch.setattr(compiled.platform, "machine", lambda: "riscv128")
    assert compiled._source_key(f, args, "b", GCC) != key
    monkeypatch.undo()
    monkeypatch.setitem(compiled._VERSIONS, GCC, "gcc (Other) 1.0")
    assert compiled._source_key(f, args, "b", GCC) != key


def test_cache_in_a_file_warns_by_default_and_raises_with_the_remedy(tmp_path, monkeypatch):
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(tmp_path / "file"))
    with pytest.raises(MicroflightError, match="MICROFLIGHT_CACHE_DIR"):
        compiled.cached_external(_tiny(2.0))
    monkeypatch.setattr(compiled, "_FALLBACK_WARNED", [False])
    monkeypatch.setattr(builds, "_BLOCK_CACHE", {})
    from test_plant_simulator import BEE, HoverController, HoverRef

    with pytest.warns(RuntimeWarning, match="interpreted.*not a writable directory"):
        log = plant.simulate(BEE, HoverController(BEE, w_pos=6.1), HoverRef(), 0.01,
                             sensing="ideal")
    assert log.t.size == 10


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0,
                    reason="root writes to read-only directories")
def test_read_only_cache_raises_with_the_remedy(tmp_path, monkeypatch):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(d))
    try:
        with pytest.raises(MicroflightError, match="MICROFLIGHT_CACHE_DIR"):
            compiled.cached_external(_tiny(3.0))
    finally:
        d.chmod(0o700)


def test_stale_build_folders_go_and_fresh_ones_stay(tmp_path, monkeypatch):
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(tmp_path))
    old, new = tmp_path / ".build_old", tmp_path / ".build_new"
    for p in (old, new):
        p.mkdir()
        (p / "x.c").write_text("int x;")
    two_hours_ago = time.time() - 7200
    os.utime(old, (two_hours_ago, two_hours_ago))
    compiled.cached_external(_tiny(4.0))  # a compile sweeps the stale folders
    assert not old.exists() and new.exists()


def _cli(cache_dir: Path, *argv: str, **env) -> subprocess.CompletedProcess:
    code = "import sys; from experiments.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, "cache", *argv], text=True,
                          capture_output=True, env=_env(cache_dir, **env), timeout=120)


@pytest.mark.integration
def test_cache_info_prune_clear_from_the_command_line(tmp_path, monkeypatch):
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compiled, "_LOADED", {})
    compiled.cached_external(_tiny(5.0))
    compiled.cached_external(_tiny(6.0))
    names = _entries(tmp_path)
    assert len(names) == 2
    old, recent = names
    stamp = time.time() - 3600
    os.utime(tmp_path / f"{old}.json", (stamp, stamp))  # used an hour ago
    info = cache.info()
    assert [e.name for e in info.entries] == [recent, old] and all(e.valid for e in info.entries)
    assert info.location == tmp_path and info.size == sum(e.size for e in info.entries)
    out = _cli(tmp_path, "info")
    assert out.returncode == 0, out.stderr
    assert str(tmp_path) in out.stdout and old in out.stdout and recent in out.stdout
    keep = next(e.size for e in info.entries if e.name == recent)
    out = _cli(tmp_path, "prune", "--max-size", str(keep))
    assert out.returncode == 0 and "deleted 1 entry" in out.stdout
    assert _entries(tmp_path) == [recent]  # the least recently used went
    out = _cli(tmp_path, "prune", "--max-size", "lots")
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    assert "Traceback" not in out.stderr
    busy, left = tmp_path / ".build_busy", tmp_path / ".build_left"
    busy.mkdir()
    left.mkdir()
    os.utime(left, (stamp, stamp))  # an hour old: no compile runs that long
    out = _cli(tmp_path, "clear")
    assert out.returncode == 0 and "deleted 1 entry" in out.stdout
    assert _entries(tmp_path) == [] and cache.info().entries == ()
    assert busy.exists() and not left.exists()  # a compile in progress keeps its folder


def test_size_cap_prunes_least_recently_used_after_a_compile(tmp_path, monkeypatch):
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compiled, "_LOADED", {})
    compiled.cached_external(_tiny(7.0))
    (first,) = _entries(tmp_path)
    size = cache.info().size
    monkeypatch.setenv("MICROFLIGHT_CACHE_MAX_SIZE", str(int(size * 1.5)))
    compiled.cached_external(_tiny(8.0))
    (second,) = _entries(tmp_path)
    assert second != first  # the new entry stays, the older one made room
    assert cache.parse_size("500M") == cache.DEFAULT_MAX_SIZE == 500 * 10**6
    assert cache.parse_size("1.5GiB") == int(1.5 * 2**30)
    with pytest.raises(MicroflightError, match="size"):
        cache.parse_size("-3")


def test_a_compiler_that_builds_garbage_gives_a_compile_error_not_a_crash(tmp_path, monkeypatch):
    """The rebuilt library must load too; when it does not, CompileError (the fallback's
    trigger) names it and the broken entry is gone."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "gcc"
    fake.write_text(f'#!/bin/sh\ncase "$1" in --version) exec {GCC} "$@";; esac\n'
                    'while [ $# -gt 0 ]; do [ "$1" = "-o" ] && out="$2"; shift; done\n'
                    'echo garbage > "$out"\n')
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(tmp_path / "cache"))
    with pytest.raises(compiled.CompileError, match="freshly built library .* cannot be loaded"):
        compiled.cached_external(_tiny(9.0))
    assert _entries(tmp_path / "cache") == []


@pytest.mark.integration
def test_cache_info_says_what_each_entry_flies(clean, tmp_path, monkeypatch):
    """Cache info names robot, controller, latency, size and last use per entry, not bare hashes;
    an entry written before manifests said shows "unknown"."""
    d = tmp_path / "cache"
    shutil.copytree(clean[0], d)
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(d))
    (name,) = _entries(d)
    out = _cli(d, "info")
    assert out.returncode == 0, out.stderr
    (row,) = [line for line in out.stdout.splitlines() if name in line]
    size = (d / f"{name}.so").stat().st_size + (d / f"{name}.json").stat().st_size
    used = time.strftime("%Y-%m-%d %H:%M", time.gmtime((d / f"{name}.json").stat().st_mtime))
    assert row.split()[:4] == ["bee++", "TestHover", "ideal", "sensing"]
    assert f"{size / 1000:.1f} kB" in row and used in row
    (entry,) = cache.info().entries
    assert (entry.robot, entry.controller, entry.latency) == ("bee++", "TestHover",
                                                             "ideal sensing")
    manifest = d / f"{name}.json"  # as the previous version wrote it
    meta = json.loads(manifest.read_text())
    manifest.write_text(json.dumps({k: v for k, v in meta.items()
                                    if k not in ("robot", "controller", "latency")}))
    out = _cli(d, "info")
    (row,) = [line for line in out.stdout.splitlines() if name in line]
    assert row.split()[:3] == ["unknown"] * 3 and "invalid" not in row


def test_a_block_label_names_the_latency_in_milliseconds():
    from test_plant_simulator import BEE, HoverController

    label = builds._label(BEE, HoverController(BEE), plant.Sensing(latency=0.006))
    assert label == dict(robot="bee++", controller="TestHover", latency="6 ms")
