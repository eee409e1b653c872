"""The MPC's QP solver inside the step: a CasADi conic function, called only on solve steps.

An SX ``if_else``, or a ``Function.conditional`` called with SX arguments, evaluates both of its
branches; DAQP's set-up (factorizing ``H``, forming its dual) costs as much on a trivial problem
as on the real one (measured: a hold step cost 80 % of a solve).  :func:`solve_or_hold` is
therefore an MX function holding a ``Function.conditional`` (solve or hold), marked
``never_inline``, so that the SX step holds it as one call node and only the branch taken runs,
interpreted and in the generated C alike.
"""

from __future__ import annotations

import casadi as ca

from controllers.mpc.qp import Structure

__all__ = ["conic", "solve_or_hold"]


def conic(st: Structure, solver: str, max_iter: int) -> ca.Function:
    """The CasADi conic solver of the QP: silenced, at most ``max_iter`` iterations, no error on
    failure (the step tests the solution itself).

    Parameters
    ----------
    st : Structure
        The QP's structure (sizes, constraint matrix).
    solver : str
        ``"daqp"`` or ``"qrqp"``.
    max_iter : int
        Iteration bound.

    Returns
    -------
    casadi.Function
    """
    spec = {"h": ca.Sparsity.dense(st.n_v, st.n_v), "a": ca.DM(st.A_qp).sparsity()}
    if solver == "qrqp":
        opts = {"print_iter": False, "print_header": False, "print_info": False,
                "max_iter": max_iter, "error_on_fail": False}
    else:
        opts = {"error_on_fail": False, "daqp": {"iter_limit": max_iter}}
    return ca.conic("mpc_qp", solver, spec, opts)


def solve_or_hold(st: Structure, solver: str, max_iter: int) -> ca.Function:
    """``Function('mpc_solve_or_hold', [tick, h, g, lba, uba, lbx, ubx, x0],
    [x, lam_a, lam_x])``: the conic solver's solution when ``tick`` is non-zero, else ``x0``
    with zero multipliers, without calling the solver (module docstring).

    Parameters
    ----------
    st : Structure
        The QP's structure.
    solver : str
        ``"daqp"`` or ``"qrqp"``.
    max_iter : int
        Iteration bound.

    Returns
    -------
    casadi.Function
    """
    nv, na = st.n_v, st.A_qp.shape[0]
    args = [ca.MX.sym("h", nv, nv), ca.MX.sym("g", nv), ca.MX.sym("lba", na),
            ca.MX.sym("uba", na), ca.MX.sym("lbx", nv), ca.MX.sym("ubx", nv),
            ca.MX.sym("x0", nv)]
    h, g, lba, uba, lbx, ubx, x0 = args
    sol = conic(st, solver, max_iter)(h=h, g=g, a=ca.DM(st.A_qp), lba=lba, uba=uba, lbx=lbx,
                                      ubx=ubx, x0=x0)
    solve = ca.Function("mpc_solve", args, [sol["x"], sol["lam_a"], sol["lam_x"]])
    hold = ca.Function("mpc_hold", args, [x0, ca.MX.zeros(na), ca.MX.zeros(nv)])
    switch = ca.Function.conditional("mpc_switch", [hold], solve)
    tick = ca.MX.sym("tick")
    return ca.Function("mpc_solve_or_hold", [tick, *args], switch(tick, *args),
                       ["tick", "h", "g", "lba", "uba", "lbx", "ubx", "x0"],
                       ["x", "lam_a", "lam_x"], {"never_inline": True})
