"""The symbolic programs every printer of the closed forms starts from (internal).

One home for what the numpy and ``math``-module kernels (:mod:`ppm_pin.paper.symbolic.numeric`), the
compiled extension modules (:mod:`ppm_pin.paper.symbolic.compiled`) and the controller's C
(:mod:`ppm_pin.paper.symbolic.codegen`) share, so they evaluate the same algebra:

- the six entries of a model kind (:func:`_model_entries`), rewritten into the evaluation form of
  :mod:`ppm_pin.paper.symbolic._forms` (:func:`evaluation_form`) and their partials
  (:mod:`ppm_pin.paper.symbolic.derivatives`), both disk-cached (:mod:`ppm_pin.paper.symbolic.cache`);
- the symbols of the second stage (the entries and partials by name, forces, accelerations,
  ``det M`` and its reciprocal) and the eq. (3) stages on them: the 2x2 solve by Cramer's rule
  and the derivatives of both dynamics directions (:func:`_linear_algebra`, :func:`_det_stage`,
  :func:`_solve_plan`);
- the staged, CSE'd program of a set of outputs (:func:`_kernel_program`), which the numpy
  kernels and the compiled modules each write out in their own language.

Nothing here prints code or substitutes parameter values; the modules above do.
"""

from __future__ import annotations

import sympy as sp

from ...errors import UnknownNameError
from . import _forms
from .cache import _disk_cached
from .derivatives import _PARTIALS, _partial_exprs
from .paper import ENTRIES, paper_entry

__all__ = ["evaluation_form", "F1", "F3"]


def _model_entries(kind: str) -> dict[str, sp.Expr]:
    """The six symbolic entries of ``kind`` (``"paper"`` or ``"derived"``), in q, qd and parameters."""
    if kind == "paper":
        return {e: paper_entry(e) for e in ENTRIES}
    if kind == "derived":
        from .derived import _derived_entry

        return {e: _derived_entry(e) for e in ENTRIES}
    raise UnknownNameError(f"unknown model kind {kind!r}; expected 'paper' or 'derived'")


@_disk_cached
def _symbolic_form(kind: str) -> _forms.EvaluationForm:
    return _forms.evaluation_form(_model_entries(kind))


def evaluation_form(kind: str) -> _forms.EvaluationForm:
    """The entries of ``kind`` rewritten exactly in ``c = (d3 - d1)/2l``, ``z = 1/(1 - c^2)``, ``v = d3dot - d1dot``.

    The public door to the form the kernels and the generated C are compiled from
    (:class:`~ppm_pin.paper.symbolic._forms.EvaluationForm`; its symbols are
    ``form.c``, ``form.z``, ``form.v``). Cached: the sympy work happens once per kind.

    Raises:
        UnknownNameError: ``kind`` is not ``"paper"`` or ``"derived"``.
    """
    return _symbolic_form(kind)


@_disk_cached
def _partial_form(kind: str) -> dict[str, sp.Expr]:
    return _partial_exprs(_symbolic_form(kind))


def _cheap(expr: sp.Expr) -> bool:
    """A symbol, a number or a negated symbol: substituted into later stages rather than assigned."""
    return expr.is_Symbol or expr.is_Number or (expr.is_Mul and len(expr.args) == 2 and expr.args[0] == -1)


def _reciprocal(expr: sp.Expr) -> bool:
    """``1/x`` of a symbol ``x``."""
    return expr.is_Pow and expr.args[1] == -1 and expr.args[0].is_Symbol


def _kernel_program(prelude_symbols, outputs: dict, stages: tuple = (), divide: bool = False):
    """``(prelude symbols needed, [(symbol, expression)] assignments, [output expressions])``.

    ``stages`` (optional, a sequence of ``{symbol: expression}``) are computed first, in order,
    each CSE'd on its own and assigned to its symbols, which later stages and ``outputs`` use
    (e.g. the entries of M and C feeding the 2x2 solve), so a later stage is not expanded into
    an earlier one. A stage value that is only a symbol or its negative is substituted into
    later stages instead (sympy then folds the signs). With ``divide``, a common reciprocal
    ``1/x`` that CSE extracted is substituted back too, so each use divides by ``x`` (for the
    ``out=`` kernels: two divisions are two passes over the block, a reciprocal and two
    products three).
    """
    first = stages[0] if stages else outputs
    needed = set().union(*(e.free_symbols for e in first.values()))
    if needed & {_forms.c_sym, _forms.z_sym}:
        needed |= {_forms.u_sym, _forms.c_sym}
    prelude = [sym for sym in prelude_symbols if sym in needed]
    program: list = []
    aliases: dict = {}
    for i, block in enumerate((*stages, outputs)):
        exprs = [sp.sympify(e).xreplace(aliases) for e in block.values()]
        reps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols(f"x{i}_"), optimizations="basic")
        for sym, expr in reps:
            expr = expr.xreplace(aliases)
            if _cheap(expr) or (divide and _reciprocal(expr)):
                aliases[sym] = expr
            else:
                program.append((sym, expr))
        reduced = [e.xreplace(aliases) for e in reduced]
        if block is outputs:
            return prelude, program, reduced
        for sym, expr in zip(block, reduced):
            if _cheap(expr):
                aliases[sym] = expr
            else:
                program.append((sym, expr))
    raise AssertionError("unreachable")  # pragma: no cover


# Symbols of the second stage: the entries and partials by name, forces and accelerations.
_ENTRY_SYMBOLS = {e: sp.Symbol(e) for e in ENTRIES}
_PARTIAL_SYMBOLS = {p: sp.Symbol(p) for p in _PARTIALS}
F1, F3 = sp.symbols("F1 F3", real=True)
_QDD1, _QDD3 = sp.symbols("qdd1 qdd3", real=True)
_IDET = sp.Symbol("idet", real=True)  # 1 / det M
_DET = sp.Symbol("det", real=True)  # det M


def _matrices():
    """M, C, [dM/dd1, dM/dd3], [dC/dd1, dC/dd3, dC/dd1dot, dC/dd3dot] as sympy matrices of stage symbols."""
    E, P = _ENTRY_SYMBOLS, _PARTIAL_SYMBOLS
    M = sp.Matrix([[E["M11"], E["M12"]], [E["M21"], E["M22"]]])
    C = sp.Matrix([E["C1"], E["C2"]])
    dM = [
        sp.Matrix([[P[f"d{e}_d{v}"] for e in row] for row in (("M11", "M12"), ("M21", "M22"))])
        for v in ("d1", "d3")
    ]
    dC = [sp.Matrix([P[f"dC1_d{v}"], P[f"dC2_d{v}"]]) for v in ("d1", "d3", "d1dot", "d3dot")]
    return M, C, dM, dC


def _linear_algebra() -> dict[str, dict[str, sp.Expr]]:
    """The second stages: the eq. (3) solve and the derivatives of both dynamics directions.

    With ``qdd = M^{-1} (F - C)`` (eq. (3) solved by Cramer's rule),

    .. math::

        \\frac{\\partial \\ddot q}{\\partial q_k} = -M^{-1}\\Big(\\frac{\\partial M}{\\partial q_k}\\ddot q
            + \\frac{\\partial C}{\\partial q_k}\\Big), \\quad
        \\frac{\\partial \\ddot q}{\\partial \\dot q_k} = -M^{-1}\\frac{\\partial C}{\\partial \\dot q_k},
        \\quad \\frac{\\partial \\ddot q}{\\partial F} = M^{-1};

    and with ``F = M qdd + C``: ``dF/dq_k = dM/dq_k qdd + dC/dq_k``, ``dF/dqd_k = dC/dqd_k``,
    ``dF/dqdd = M``. Outputs are row-major (``[i, j] = d out_i / d in_j``).
    """
    M, C, dM, dC = _matrices()
    Minv = sp.Matrix([[M[1, 1], -M[0, 1]], [-M[1, 0], M[0, 0]]]) * _IDET  # adjugate / det
    qdd = Minv * (sp.Matrix([F1, F3]) - C)
    a = sp.Matrix([_QDD1, _QDD3])
    d_q = sp.Matrix.hstack(*(-Minv * (dM[k] * a + dC[k]) for k in range(2)))
    d_qd = sp.Matrix.hstack(*(-Minv * dC[k] for k in (2, 3)))
    f_q = sp.Matrix.hstack(*(dM[k] * a + dC[k] for k in range(2)))
    f_qd = sp.Matrix.hstack(dC[2], dC[3])

    def flat(name, A):
        return {f"{name}{i}{j}": A[i, j] for i in range(2) for j in range(2)}

    adj = sp.Matrix([[M[1, 1], -M[0, 1]], [-M[1, 0], M[0, 0]]])
    divided = adj * (sp.Matrix([F1, F3]) - C) / _DET
    return {
        "det": {_IDET: 1 / (M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0])},
        "det_value": {_DET: M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]},
        "forward_divided": {"qdd1": divided[0], "qdd3": divided[1]},
        "solve": {_QDD1: qdd[0], _QDD3: qdd[1]},
        "forward": {"qdd1": qdd[0], "qdd3": qdd[1]},
        "inverse": {"F1": (M * a + C)[0], "F3": (M * a + C)[1]},
        "forward_derivatives": {**flat("a_q", d_q), **flat("a_qd", d_qd), **flat("a_F", Minv)},
        "inverse_derivatives": {**flat("f_q", f_q), **flat("f_qd", f_qd), **flat("f_qdd", M)},
    }


def _det_stage(entry_stage: dict, algebra: dict) -> dict:
    """``{det: det M}``, in the form variables when that is cheaper than from the entries (for
    the derived model ``M11 M22 - M12^2`` collapses to ``a z + b``: the ``z^2`` terms cancel exactly)."""
    det_stage = algebra["det_value"]
    direct = sp.expand(det_stage[_DET].xreplace(entry_stage))
    if sp.count_ops(direct) < sp.count_ops(det_stage[_DET]):
        return {_DET: direct}
    return det_stage


def _solve_plan(state_args, forces, accelerations, algebra, entry_stage, det_stage, full_stage) -> dict:
    """The programs of eq. (3) solved and of both derivatives, ``name -> (inputs, outputs, stages)``.

    One home for which stages each needs, shared by the ``out=`` kernels of
    :mod:`ppm_pin.paper.symbolic.numeric` and the compiled module (:mod:`ppm_pin.paper.symbolic.compiled`):
    forward dynamics by Cramer's rule on the entry stage and ``det M``; inverse dynamics
    ``M qdd + C``; the derivatives on the entries and their partials, the forward ones through
    ``1 / det M`` and the 2x2 solve.
    """
    fd_args, id_args = (*state_args, *forces), (*state_args, *accelerations)
    return {
        "forward": (fd_args, algebra["forward_divided"], (entry_stage, det_stage)),
        "inverse": (id_args, algebra["inverse"], (entry_stage,)),
        "forward_derivatives": (
            fd_args,
            algebra["forward_derivatives"],
            (full_stage, {_IDET: 1 / det_stage[_DET]}, algebra["solve"]),
        ),
        "inverse_derivatives": (id_args, algebra["inverse_derivatives"], (full_stage,)),
    }
