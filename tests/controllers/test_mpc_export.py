"""The MPC's step as C: export_c refuses it and says why (a QP-solver library), export_step_c
writes it with the library it links named, and the compiled C step equals the CasADi step."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import plant
from controllers import ModelPredictive, export_c
from controllers.mpc.export import load_step
from microflight import InvalidInput
from plant import _compiled
from plant import signals as sg

pytestmark = pytest.mark.skipif(not _compiled.compiler_available(), reason="no C compiler")


def test_export_c_refuses_the_mpc_and_names_daqp(tmp_path):
    with pytest.raises(InvalidInput, match="DAQP"):
        export_c(ModelPredictive(plant.robobee()), tmp_path / "x", name="mpc")


@pytest.mark.parametrize("make", [plant.bee_plus_plus, plant.robobee])
def test_compiled_c_step_equals_the_casadi_step_on_random_inputs(make, tmp_path):
    robot = make()
    ctrl = ModelPredictive(robot)
    f = load_step(ctrl, tmp_path)
    links = (tmp_path / "LINKS.txt").read_text()
    assert "DAQP" in links and Path(links.split("static_library: ")[1].split()[0]).exists()
    step = ctrl.step_function()
    rng = np.random.default_rng(11)
    S = ctrl._slices()
    for k in range(20):
        y = np.zeros(sg.MEAS_DIM)
        y[sg.MEAS_POS] = [0, 0, 0.15] + rng.normal(0, 0.05, 3)
        y[sg.MEAS_VEL] = rng.normal(0, 0.3, 3)
        q = np.r_[1.0, rng.normal(0, 0.3, 3)]
        y[sg.MEAS_QUAT] = q / np.linalg.norm(q)
        y[sg.MEAS_OMEGA] = rng.normal(0, 5.0, 3)
        r = np.zeros(sg.REF_DIM)
        r[sg.REF_POS] = [0, 0, 0.15]
        r[sg.REF_VEL] = rng.normal(0, 0.5, 3)
        r[sg.REF_ACC] = rng.normal(0, 5.0, 3)
        xc = ctrl.initial_state(y, r)
        xc[S["count"]] = k % ctrl.ratio  # solve and hold steps
        xc[S["xi"]] = rng.normal(0, 0.01, 4)
        xc[S["plan"]] = rng.normal(0, 0.05, xc[S["plan"]].size)
        ours = [np.array(v.full()).ravel() for v in f(xc, y, r)]
        ref = [np.array(v.full()).ravel() for v in step(xc, y, r)]
        for a, b in zip(ours, ref, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)


def test_cli_export_refuses_the_mpc_in_one_line_and_links_it_with_link_solver(tmp_path):
    import subprocess
    import sys

    run = [sys.executable, "-m", "experiments.cli", "export", "--robot", "robobee",
           "--controller", "mpc", "--name", "m", "--out", str(tmp_path / "c")]
    refused = subprocess.run(run, capture_output=True, text=True, timeout=600)
    assert refused.returncode != 0 and "--link-solver" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1
    linked = subprocess.run([*run, "--link-solver"], capture_output=True, text=True,
                            timeout=600)
    assert linked.returncode == 0, linked.stderr
    assert "links: DAQP" in linked.stdout
    built = subprocess.run(["make", "-C", str(tmp_path / "c")], capture_output=True, text=True,
                           timeout=600)
    assert built.returncode == 0, built.stderr
    assert (tmp_path / "c" / "libm.so").is_file()
    other = subprocess.run([*run[:7], "adaptive", *run[8:], "--link-solver"],
                           capture_output=True, text=True, timeout=600)
    assert other.returncode != 0 and "calls no solver" in other.stderr
