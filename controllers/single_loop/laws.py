"""The equations of the single-loop adaptive controller, one function each.

Chirarattananon, Ma, Wood, "Single-Loop Control and Trajectory Following of a Flapping-Wing
Microrobot", IEEE ICRA 2014, Sec. III, eqs. (6)-(27).  Every function takes and returns
CasADi expressions (SX, MX or DM); :mod:`controllers.single_loop` composes them into the discrete
controller step, and ``tests/controllers/test_single_loop_symbolic.py`` checks, by
differentiating the
sliding variables along the closed-loop vector field, that the laws give exactly the closed-loop
identities the paper claims.

The functions live in three modules of the package, and all of them can be imported from here:
:mod:`controllers.single_loop.surfaces` (the sliding surfaces and their references, eqs. 6, 8-10,
16-18), :mod:`controllers.single_loop.commands` (the thrust law of eqs. 13-14 and the torque law
after eq. 19) and :mod:`controllers.single_loop.adaptation` (regressors, predictor, adaptive laws
and the Lyapunov function, eqs. 15, 20-27).  The deviations listed below are the "module
docstring" their notes refer to.

Model the laws are written for (the "nominal model", paper eqs. 1, 13 and the thrust lag)::

    r''   = Gamma (z + eps_x x - eps_y y) - g n3          (x, y, z: body axes in N, R = [x y z])
    Gamma' = gamma (T_c - T_o - Gamma)                    (normalized thrust, m/s^2)
    J w'  = tau_c + tau_o - w x J w                       (body torque, N m; tau = tau_c + tau_o)

with the unknown parameters ``a = [T_o, eps_x, eps_y]`` and ``tau_o``.  Estimation errors are
``a~ = a^ - a`` (paper notation).

Deviations from the printed text (all found by the symbolic checks)
-------------------------------------------------------------------
* Eq. (13) prints ``Gamma(zdot + eps_x x - eps_y y)``; the thrust axis is ``z``, not ``zdot``.
* Torque offset sign: the paper writes ``tau = tau_c + tau_o`` (the plant's convention, kept here)
  but its law ``tau_c = tau^_o + ...`` then gives ``J S'^_tau = ... + tau^_o + tau_o``, not the
  claimed ``+ tau~_o`` of eq. (20) (the printed signs fit ``tau = tau_c - tau_o``).  We keep
  ``tau = tau_c + tau_o`` and flip the two printed signs: ``tau_c = -tau^_o + ...`` and
  ``tau^_o' = +Psi S^_tau``, which gives ``J S'^_tau = ... - tau~_o`` and the same ``V'`` (eq. 28).
* Eq. (14) prints ``Gamma^-1`` where ``gamma^-1`` (the thrust-lag rate) is meant, and a
  first-order expansion ``R33^-1 (1 - eps_x R31/R33 + eps_y R32/R33)`` of ``1/c^`` with
  ``c^ = R33 + eps^_x R31 - eps^_y R32``; we use the exact ``1/c^`` so eq. (15) holds exactly.
* Eq. (15): with the exact law the regressor entries of ``eps~_x, eps~_y`` are
  ``+R31 (mu + K_G S_G)/c^ + Gamma (R33 w_y - R32 w_z)`` and
  ``-R32 (mu + K_G S_G)/c^ + Gamma (R33 w_x - R31 w_z)``; the print has ``-R31 mu / R33`` and
  ``-R32 mu / R33`` (wrong sign on the first, ``K_G S_G`` dropped, ``c^`` linearized).
  Eq. (15) assumes the controller knows ``Gamma``; the symbolic check sets ``Gamma^ = Gamma``.
* Eq. (18) prints ``+ lambda_1 (r^(3) - r(3))`` in its second line (and ``lambda`` for
  ``lambda_1`` in the first); differentiating eq. (8) gives ``- lambda_1``, as eq. (19) has.
* The torque law after eq. (19) prints ``[eps^_x w_z', -eps^_y w_z', 0]`` and the ``eps^'`` term
  without ``J``; both must be multiplied by ``J`` (they come from ``J d/dt S^_tau``).  ``w_z'`` is
  not measured: we use the model prediction ``w_z'^`` (eq. 1 with ``tau~_o = 0``), which leaves
  ``-B tau~_o`` instead of ``-tau~_o`` in eq. (20), ``B = I + [[0, 0, -J_x eps^_x/J_z],
  [0, 0, J_y eps^_y/J_z], [0, 0, 0]]`` (:func:`torque_offset_input_matrix`); the offset law
  becomes ``tau^_o' = +Psi B^T S^_tau`` so that eq. (28) still holds exactly.
* Eq. (20): the paper's law keeps ``-(S^_tau x J w)`` in ``J S'^_tau``; it drops out of ``V'``
  because ``S^T (S x J w) = 0`` (as in the non-adaptive ``V'_tau`` after eq. 12).  The matrix
  printed after eq. (20) as ``Y_Gamma`` is ``Y_tau``.  Like the paper (Sec. III-B) the lateral
  law neglects ``Gamma'``.
* Eq. (22): the columns ``T_f x``, ``T_f y`` of ``W`` neglect ``O(eps T_o)``; we use
  ``Gamma^ = T_f - T^_o`` in their place, which makes the predictor exact (no bias of the
  ``eps`` estimates), see :func:`predictor_signals`.
* Eq. (23) prints ``epsilon = f^2(...) + W a^``; with eq. (22) ``f^2(...) = W a`` the prediction
  error ``W a~`` is ``W a^ - f^2(r'' - T_f z - g)``.  Below eq. (21) ``Gamma_f = f(T_c)`` means
  ``T_f``.
* Eq. (24) prints ``1/2 T a~^T ...`` (a stray transpose ``T``) and ``S^_tau J S^_tau`` without
  the transpose.
* Eq. (25) prints the cross term without ``S_Gamma``: it is
  ``S_Gamma gamma T~_o (-R31 eps~_x + R32 eps~_y)``.  Eq. (27) puts ``R32`` in the
  ``(eps_x, eps_y)`` slots; to cancel that cross term it must sit in the ``(T_o, eps_y)`` slots
  and carry ``S_Gamma``: ``Sigma = gamma S_Gamma / 2 [[0, -R31, R32], [-R31, 0, 0], [R32, 0, 0]]``.
* Eq. (26) prints ``Y_Gamma S_Gamma + Y_tau S_tau``; the transposes ``Y^T`` are meant.
"""

from __future__ import annotations

# Re-exports without ``__all__``: the API reference documents each function once, in the module
# that defines it.
# ruff: noqa: F401
from controllers.single_loop.adaptation import (
    altitude_regressor,
    composite_cross_term_matrix,
    lateral_regressor,
    lyapunov_function,
    parameter_rate,
    prediction_error,
    predictor_signals,
    torque_offset_input_matrix,
    torque_offset_rate,
)
from controllers.single_loop.commands import (
    altitude_feedforward,
    thrust_axis_gain,
    thrust_command,
    torque_command,
)
from controllers.single_loop.surfaces import (
    Sym,
    altitude_reference,
    altitude_sliding_variable,
    body_axis_rates,
    jerk_estimate,
    lateral_reference_jerk,
    lateral_reference_jerk_rate,
    lateral_sliding_offset,
    lateral_sliding_variable,
)
