"""trajgen.references against the papers' formulas, differentiated symbolically by CasADi."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from plant import signals
from trajgen import references as R

T = np.linspace(-0.5, 7.0, 23)


def casadi_derivatives(expr_of_t, count):
    """Derivatives 0..count-1 of a scalar CasADi expression of t, as a function of t."""
    t = ca.SX.sym("t")
    e = expr_of_t(t)
    outs = [e]
    for _ in range(count - 1):
        outs.append(ca.jacobian(outs[-1], t))
    f = ca.Function("f", [t], outs)
    return lambda tt: np.array([[float(v) for v in f(x)] for x in tt])  # (K, count)


@pytest.mark.parametrize("omega", [1.0, 2.3])
def test_infinity_is_eq21_with_exact_derivatives_to_snap(omega):
    ref = R.infinity(omega=omega)
    out = ref.reference_samples(T)
    y = casadi_derivatives(lambda t: 0.1 * ca.sin(omega * t), 5)(T)
    z = casadi_derivatives(lambda t: 0.05 * ca.sin(2 * omega * t) + 0.15, 5)(T)
    for k, sl in enumerate(
        (signals.REF_POS, signals.REF_VEL, signals.REF_ACC, signals.REF_JERK, signals.REF_SNAP)
    ):
        np.testing.assert_allclose(out[:, sl][:, 0], 0.0, atol=1e-15)
        np.testing.assert_allclose(out[:, sl][:, 1], y[:, k], atol=1e-12)
        np.testing.assert_allclose(out[:, sl][:, 2], z[:, k], atol=1e-12)
    np.testing.assert_allclose(ref.initial_position(), [0.0, 0.0, 0.15])
    assert ref.initial_yaw() == 0.0


def test_yaw_sine_is_eq19_with_exact_derivatives():
    ref = R.hover([0, 0, 0.15], yaw=R.yaw_sine())
    out = ref.reference_samples(T)
    want = casadi_derivatives(lambda t: np.pi / 4 * ca.sin(4 * t), 3)(T)
    np.testing.assert_allclose(out[:, signals.REF_YAW : signals.REF_YAW_ACC + 1], want, atol=1e-12)
    assert np.all(out[:, signals.REF_POINTING] == 0.0)
    assert ref.initial_yaw() == 0.0


def test_hover_and_yaw_steps():
    ref = R.hover((0.0, 0.0, 0.15), yaw=R.yaw_steps([0.0, 2.0, 4.0], [0.0, np.pi / 2, 0.0]))
    out = ref.reference_samples(np.array([-1.0, 0.0, 1.99, 2.0, 3.0, 4.0, 9.0]))
    np.testing.assert_allclose(out[:, signals.REF_POS], [[0, 0, 0.15]] * 7)
    assert np.all(out[:, 3:15] == 0.0)
    np.testing.assert_allclose(out[:, signals.REF_YAW], [0, 0, 0, np.pi / 2, np.pi / 2, 0, 0])
    assert np.all(out[:, signals.REF_YAW_RATE : signals.REF_YAW_ACC + 1] == 0.0)
    ref2 = R.hover([0, 0, 0.1], yaw=0.7)
    assert np.all(ref2.reference_samples(T)[:, signals.REF_YAW] == 0.7)
    assert ref2.initial_yaw() == 0.7
    one = R.yaw_steps([1.0], [0.4])  # a single entry: that yaw before and after
    assert np.all(one.yaw_samples(np.array([0.0, 1.0, 5.0]))[:, 0] == 0.4)
    with pytest.raises(ValueError, match="times"):
        R.yaw_steps([], [])


def test_yaw_pointing_sets_flag_and_point_and_initial_yaw_from_eq20():
    point = [0.1, 0.0, 0.15]
    ref = R.hover([0, 0, 0.15], yaw=R.yaw_pointing(point, t_on=2.0, yaw_before=0.3))
    out = ref.reference_samples(np.array([0.0, 1.9, 2.0, 5.0]))
    np.testing.assert_array_equal(out[:, signals.REF_POINTING], [0.0, 0.0, 1.0, 1.0])
    np.testing.assert_allclose(out[:, signals.REF_POINT], [point] * 4)
    assert np.all(out[:, signals.REF_YAW] == 0.3)
    assert ref.initial_yaw() == 0.3  # before t_on
    on = R.hover([0.0, 0.0, 0.15], yaw=R.yaw_pointing([-0.1, -0.1, 0.15]))
    assert on.initial_yaw() == pytest.approx(np.arctan2(-0.1, -0.1))  # atan2, behind the robot
    # the controller resolves the same sample with plant.signals.resolve_yaw
    psi, dpsi, _ = signals.resolve_yaw(
        ca.DM(on.reference_samples(np.zeros(1))[0]), ca.DM([0.0, 0.0, 0.15])
    )
    assert float(psi) == pytest.approx(on.initial_yaw()) and float(dpsi) == 0.0


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda: R.hover([0, 0]), "position"),
        (lambda: R.hover([0, 0, np.nan]), "position"),
        (lambda: R.hover([0, 0, 0], yaw="north"), "yaw"),
        (lambda: R.infinity(omega=0.0), "omega"),
        (lambda: R.yaw_steps([0, 1], [0.0]), "angles"),
        (lambda: R.yaw_steps([1, 0], [0.0, 1.0]), "times"),
        (lambda: R.yaw_sine(amplitude=np.inf), "amplitude"),
        (lambda: R.yaw_pointing([0, 0]), "point"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_any_object_with_yaw_samples_is_a_yaw_reference():
    class Ramp:
        def yaw_samples(self, t):
            t = np.asarray(t, float)
            return np.stack([0.5 * t, 0.5 + 0 * t, 0 * t], axis=1)

    ref = R.hover([0, 0, 0.15], yaw=Ramp())
    out = ref.reference_samples(np.array([0.0, 2.0]))
    np.testing.assert_allclose(out[:, signals.REF_YAW], [0.0, 1.0])
    np.testing.assert_allclose(out[:, signals.REF_YAW_RATE], [0.5, 0.5])
    assert np.all(out[:, signals.REF_POINTING] == 0.0) and ref.initial_yaw() == 0.0
