"""The compile cache is its user's alone: nothing another user could write is ever loaded.

The attacker plants a library whose constructor writes a marker file (its
code running as the victim is the attack), with a manifest carrying its own SHA-256 and size.
"Another user" is uid 65534 (nobody), made with ``setpriv`` (the tests run as root here and in
CI; they skip where that is impossible), or a file handed to it with ``os.chown``; the victim is
the test process (root), or an unprivileged uid in a subprocess that dropped root with
``os.setuid``.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import plant
from microflight import CompileError
from plant import _builds as builds
from plant import _compiled as compiled
from plant import _entries as entries
from plant import _private as private
from plant import cache

ROOT = Path(__file__).resolve().parents[2]
GCC = shutil.which("gcc") or shutil.which("cc")
NOBODY = 65534
pytestmark = pytest.mark.skipif(GCC is None, reason="no C compiler")
AS_ROOT = pytest.mark.skipif(
    not hasattr(os, "geteuid") or os.geteuid() != 0 or shutil.which("setpriv") is None,
    reason="acting as a second user needs root and setpriv")


def _mode(path: Path) -> int:
    return stat.S_IMODE(os.lstat(path).st_mode)


def _tiny(k: float) -> ca.Function:
    x = ca.SX.sym("x", 2)
    return ca.Function(f"tiny{k:g}", [x], [ca.cos(x) * k])


def _name(f: ca.Function) -> str:
    """The entry name the victim will look for: the key is predictable."""
    return compiled.PREFIX + compiled._source_key(f, f.sx_in(), "microflight_block", GCC)


@pytest.fixture
def area():
    """A folder in /tmp every uid can reach (pytest's own tmp folders are root's alone)."""
    d = Path(tempfile.mkdtemp(prefix="mf-private-", dir="/tmp"))
    d.chmod(0o777)
    yield d
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture
def fresh(monkeypatch):
    """No library loaded by this process, no fallback warned yet."""
    builds.clear_caches()
    monkeypatch.setattr(compiled, "_FALLBACK_WARNED", [False])
    yield
    builds.clear_caches()


def _evil(area: Path) -> tuple[Path, Path]:
    """A library whose constructor writes ``area/ran`` (the planted code, run as its loader)."""
    marker, src, lib = area / "ran", area / "evil.c", area / "evil.so"
    src.write_text('#include <stdio.h>\n__attribute__((constructor)) static void planted(void)'
                   f'{{ FILE *f = fopen("{marker}", "w"); if (f) {{ fputs("ran", f); '
                   'fclose(f); } }\n')
    subprocess.run([GCC, "-shared", "-fPIC", "-o", str(lib), str(src)], check=True)
    lib.chmod(0o755)
    return lib, marker


def _manifest_for(lib: Path, name: str, where: Path) -> Path:
    """A manifest that matches ``lib`` byte for byte (integrity is not origin)."""
    where.write_text(json.dumps(dict(name=name, sha256=entries.sha256_file(lib),
                                     size=lib.stat().st_size)))
    where.chmod(0o644)
    return where


def _as_nobody(script: str) -> None:
    subprocess.run(["setpriv", f"--reuid={NOBODY}", f"--regid={NOBODY}", "--clear-groups",
                    "sh", "-ec", script], check=True, timeout=30)


def _plant_as_nobody(area: Path, folder: Path, name: str, mkdir: bool = True) -> Path:
    """As uid 65534: (make ``folder`` mode 777 and) plant the evil library as entry ``name``,
    its matching manifest, and the lock as a link to a file that does not exist yet."""
    lib, _ = _evil(area)
    manifest = _manifest_for(lib, name, area / "evil.json")
    target = area / "created-by-the-victim"
    _as_nobody((f"mkdir -m 777 {folder}\n" if mkdir else "") +
               f"cp {lib} {folder}/{name}.so\ncp {manifest} {folder}/{name}.json\n"
               f"ln -s {target} {folder}/{name}.lock\n")
    return target


def test_umask_002_still_gives_a_private_cache(tmp_path, monkeypatch, fresh):
    """S5: with a group-writable umask the folder (and missing parents) are 0o700, the library
    0o700, manifest and lock 0o600 (today: 775 / 775 / 664)."""
    d = tmp_path / "a" / "b" / "cache"
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(d))
    old = os.umask(0o002)
    try:
        f = _tiny(11.0)
        g = compiled.cached_external(f)
    finally:
        os.umask(old)
    assert np.allclose(np.asarray(g([0.3, 1.0])).ravel(), 11.0 * np.cos([0.3, 1.0]))
    name = _name(f)
    assert [_mode(p) for p in (tmp_path / "a", tmp_path / "a" / "b", d)] == [0o700] * 3
    assert _mode(d / f"{name}.so") == 0o700
    assert _mode(d / f"{name}.json") == _mode(d / f"{name}.lock") == 0o600


@pytest.mark.integration
@AS_ROOT
def test_another_users_world_writable_cache_is_never_loaded(area, monkeypatch, fresh):
    """S3 and S4: uid 65534 makes the cache folder (mode 777), plants a library with a matching
    manifest and the lock as a link to a missing file.  A flight warns once and flies
    interpreted (compile=None); compile=True raises CompileError, even after that fallback; the
    planted code never runs, no file is created through the link, nothing is written there."""
    side = area / "side"  # the victim's own cache, to learn the flight's block name
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(side))
    from test_plant_simulator import BEE, HoverController, HoverRef

    def fly(compile):
        return plant.simulate(BEE, HoverController(BEE, w_pos=7.3), HoverRef(), 0.01,
                              sensing="ideal", compile=compile)

    expected = fly(True).position
    (name,) = [p.stem for p in side.glob("microflight_*.so")]
    builds.clear_caches()
    folder = area / "shared-cache"
    target = _plant_as_nobody(area, folder, name)
    planted = sorted(os.listdir(folder))
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(folder))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = fly(None)
    assert not (area / "ran").exists(), "the planted library ran as the victim"
    refusal = private.refusal(folder, f"is owned by uid 65534, not by you (uid {os.geteuid()})")
    assert [str(w.message) for w in caught if "interpreted" in str(w.message)] == [
        f"microflight: flights run interpreted (about 10x slower than compiled) because the "
        f"compiled block could not be built: {refusal}; pass compile=False to choose this and "
        f"silence the warning"]
    assert np.allclose(log.position, expected, atol=1e-12)
    with pytest.raises(CompileError, match=r"owned by uid 65534.*MICROFLIGHT_CACHE_DIR"):
        fly(True)
    assert not (area / "ran").exists(), "the planted library ran as the victim"
    assert not target.exists(), "the lock link was followed"
    assert sorted(os.listdir(folder)) == planted
    assert "owned by uid 65534" in cache.info().problem
    with pytest.raises(CompileError, match="owned by uid 65534"):
        cache.clear()
    assert sorted(os.listdir(folder)) == planted


@pytest.mark.integration
@AS_ROOT
def test_own_cache_writable_by_others_is_refused(area, monkeypatch, fresh):
    """S3: the victim's own folder, mode 777 (a loose umask or chmod): uid 65534 plants a
    library there; it is not loaded, and ``cache info`` / ``clear`` say why."""
    folder = area / "mine"
    folder.mkdir()
    folder.chmod(0o777)
    f = _tiny(12.0)
    target = _plant_as_nobody(area, folder, _name(f), mkdir=False)
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(folder))
    with pytest.raises(CompileError, match=r"writable by its group and others \(mode 777\)"):
        compiled.cached_external(f)
    assert not (area / "ran").exists() and not target.exists()
    env = dict(os.environ, MICROFLIGHT_CACHE_DIR=str(folder), PYTHONPATH=str(ROOT))
    code = "import sys; from experiments.cli import main; sys.exit(main(sys.argv[1:]))"
    out = subprocess.run([sys.executable, "-c", code, "cache", "info"], env=env, text=True,
                         capture_output=True, timeout=60)
    assert out.returncode == 0 and "NOT USED" in out.stdout and "mode 777" in out.stdout
    out = subprocess.run([sys.executable, "-c", code, "cache", "clear"], env=env, text=True,
                         capture_output=True, timeout=60)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "mode 777" in out.stderr


def _symlinks(area: Path, d: Path, name: str) -> None:
    """Library and manifest as links to the evil library and its matching manifest."""
    lib, _ = _evil(area)
    manifest = _manifest_for(lib, name, area / "evil.json")
    stamp = time.time() - 7200
    os.utime(manifest, (stamp, stamp))
    (d / f"{name}.so").symlink_to(lib)
    (d / f"{name}.json").symlink_to(manifest)


@pytest.mark.parametrize("how", ["symlink", "foreign owner", "group-writable"])
def test_an_entry_not_yours_in_your_folder_is_rebuilt_not_loaded(area, tmp_path, monkeypatch,
                                                                  fresh, how):
    """S4 (a library link with a matching manifest) and entries left from a time the folder was
    loose (another owner; group-writable, as today's umask-002 caches): never loaded, deleted
    and rebuilt with a warning; a link's target is not touched (no utime through it)."""
    if how == "foreign owner" and os.geteuid() != 0:
        pytest.skip("handing a file to another uid needs root")
    d = tmp_path / "cache"
    d.mkdir(mode=0o700)
    f = _tiny(13.0)
    name = _name(f)
    if how == "symlink":
        _symlinks(area, d, name)
        problem = "is a symbolic link"
    else:
        lib, _ = _evil(area)
        shutil.copy(lib, d / f"{name}.so")
        _manifest_for(lib, name, d / f"{name}.json")
        for p in (d / f"{name}.so", d / f"{name}.json"):
            if how == "foreign owner":
                os.chown(p, NOBODY, NOBODY)
            else:
                p.chmod(0o664)
        problem = "owned by uid 65534" if how == "foreign owner" else "writable by its group"
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(d))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        g = compiled.cached_external(f)
    assert not (area / "ran").exists(), "the planted library ran"
    assert any(problem in str(w.message) and "deleting and rebuilding" in str(w.message)
               for w in caught), [str(w.message) for w in caught]
    assert np.allclose(np.asarray(g([0.5, 2.0])).ravel(), 13.0 * np.cos([0.5, 2.0]))
    for p in (d / f"{name}.so", d / f"{name}.json"):
        st = os.lstat(p)
        assert stat.S_ISREG(st.st_mode) and st.st_uid == os.geteuid()
        assert private.untrusted(st) is None
    if how == "symlink":
        assert (area / "evil.json").stat().st_mtime < time.time() - 3600  # not touched


def test_a_lock_link_is_never_followed(area, tmp_path, monkeypatch, fresh):
    """S4: the lock as a link to a path that does not exist: the path is not created; the link
    is replaced by a private lock file, with a warning."""
    d = tmp_path / "cache"
    d.mkdir(mode=0o700)
    f = _tiny(14.0)
    name = _name(f)
    target = area / "created-by-the-victim"
    (d / f"{name}.lock").symlink_to(target)
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(d))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        compiled.cached_external(f)
    assert not os.path.lexists(target), "the lock link was followed"
    assert any("lock file" in str(w.message) and "is a symbolic link; deleting it"
               in str(w.message) for w in caught)
    lock = d / f"{name}.lock"
    assert stat.S_ISREG(os.lstat(lock).st_mode) and _mode(lock) == 0o600


def test_a_symlinked_cache_folder_is_refused(area, tmp_path, monkeypatch, fresh):
    """The cache folder itself a link (to a folder that would pass): not used."""
    real = tmp_path / "real"
    real.mkdir(mode=0o700)
    link = area / "link"
    link.symlink_to(real)
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(link))
    with pytest.raises(CompileError, match="is a symbolic link"):
        compiled.cached_external(_tiny(15.0))
    assert os.listdir(real) == []


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="no /proc/self/fd")
def test_the_library_loaded_is_the_one_checked(area, tmp_path, monkeypatch, fresh):
    """A library replaced between its check and its load (a check-then-open window): the
    checked file is loaded, through its descriptor, not whatever the path names now."""
    d = tmp_path / "cache"
    monkeypatch.setenv("MICROFLIGHT_CACHE_DIR", str(d))
    f = _tiny(16.0)
    compiled.cached_external(f)
    builds.clear_caches()
    lib, _ = _evil(area)
    name = _name(f)
    real_check = entries.checked_library

    def check_then_swap(dir_fd, entry, checksum=True):
        fd = real_check(dir_fd, entry, checksum)
        shutil.copy(lib, d / "swap.so")
        os.replace(d / "swap.so", d / f"{name}.so")  # as a racing writer would
        return fd

    monkeypatch.setattr(entries, "checked_library", check_then_swap)
    g = compiled.cached_external(f)
    assert not (area / "ran").exists(), "the swapped-in library was loaded"
    assert np.allclose(np.asarray(g([0.1, 0.2])).ravel(), 16.0 * np.cos([0.1, 0.2]))


VICTIM = textwrap.dedent("""
    import os, sys
    import casadi as ca
    from microflight import CompileError
    from plant import _compiled
    os.setgroups([]); os.setgid({uid}); os.setuid({uid})  # the victim: an unprivileged user
    x = ca.SX.sym("x", 2)
    f = ca.Function("tiny17", [x], [ca.cos(x) * 17.0])
    os.environ["MICROFLIGHT_CACHE_DIR"] = {foreign!r}
    try:
        _compiled.cached_external(f)
        print("LOADED FOREIGN")
    except CompileError as exc:
        print("REFUSED", exc)
    os.environ["MICROFLIGHT_CACHE_DIR"] = {own!r}
    g = _compiled.cached_external(f)
    print("OWN", float(g([0.0, 1.0])[0]), _compiled.COMPILES[0])
""")


@AS_ROOT
def test_an_unprivileged_victim_refuses_another_users_cache(area):
    """The victim an unprivileged uid (65534), the attacker another one (65533): the
    attacker's mode-777 cache is refused; the victim's own cache is made and used."""
    attacker = 65533
    folder = area / "attackers"
    subprocess.run(["setpriv", f"--reuid={attacker}", f"--regid={attacker}", "--clear-groups",
                    "mkdir", "-m", "777", str(folder)], check=True, timeout=30)
    own = area / "victim" / "cache"
    code = VICTIM.format(uid=NOBODY, foreign=str(folder), own=str(own))
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1", HOME=str(area))
    proc = subprocess.run([sys.executable, "-c", code], env=env, text=True, capture_output=True,
                          timeout=120, cwd=str(area))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f"REFUSED the compile cache {folder} is owned by uid {attacker}" in proc.stdout
    assert "OWN 17.0 1" in proc.stdout
    assert os.listdir(folder) == []
    assert os.lstat(own).st_uid == NOBODY and _mode(own) == _mode(own.parent) == 0o700


FIFO = textwrap.dedent("""
    import warnings
    import casadi as ca
    from plant import _compiled
    x = ca.SX.sym("x", 2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        g = _compiled.cached_external(ca.Function("tiny18", [x], [ca.cos(x) * 18.0]))
    print("VALUE", float(g([0.0, 1.0])[0]))
    for w in caught:
        print("WARNING", w.message)
""")


def test_a_fifo_in_place_of_the_manifest_does_not_hang_the_flight(tmp_path):
    """A FIFO as the manifest (left from a time the folder was loose): a plain read open
    would wait forever for a writer; it is refused and rebuilt."""
    d = tmp_path / "cache"
    d.mkdir(mode=0o700)
    x = ca.SX.sym("x", 2)
    name = _name(ca.Function("tiny18", [x], [ca.cos(x) * 18.0]))
    lib, _ = _evil(tmp_path)
    shutil.copy(lib, d / f"{name}.so")
    os.mkfifo(d / f"{name}.json", 0o600)
    env = dict(os.environ, MICROFLIGHT_CACHE_DIR=str(d), PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", FIFO], env=env, text=True,
                          capture_output=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "VALUE 18.0" in proc.stdout
    assert "has a manifest that is not a regular file; deleting and rebuilding" in proc.stdout
    assert not (tmp_path / "ran").exists()
