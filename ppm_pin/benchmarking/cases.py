"""The benchmark rows, anchor first: :func:`default_cases`.

Rows (keys in brackets), one module per family:

- :mod:`.reference_cases`: ``pin.constraintDynamics`` on the closed chain, called directly on the
  reference model's Pinocchio model/data/constraints with consistent full states (the anchor, ratio 1)
  [``constraint_dynamics``]; ``ReferenceModel``: ``mass_matrix`` + ``bias``, ``dynamics`` (one pass),
  ``forward_dynamics``, ``inverse_dynamics`` [``reference_*``];
- :mod:`.closed_form_cases`: the derived closed form: one state from Python (unchecked
  ``fast_dynamics`` and the checked ``dynamics``), vectorised ``dynamics`` and ``forward_dynamics``
  per state [``derived_*``];
- :mod:`.cases_derivatives`: the closed forms' analytical derivatives and Pinocchio's
  ``aba``/``computeABADerivatives`` anchor [``derived_*_derivatives_*``, ``pinocchio_aba*``];
- :mod:`.generated_c_cases`: the generated C through ctypes: one call per state and batched [``c_*``];
- :mod:`.harness_cases`: the validation harness over ``n_harness`` states [``harness_*``];
- :mod:`.simulation_cases`: the paper's protocol in closed loop (0.2 s, 2 kHz control, 20 kHz RK4)
  with the Pinocchio plant and with the closed-form plant [``simulation_*``];
- :mod:`.mujoco_cases`: MuJoCo ``mj_forward`` at default and stiffest constraint settings [``mujoco_*``];
- :mod:`.cases_closed_chain`: the general engine on the PPM and on every engine test mechanism (full
  state, warm-started dynamics, forward, inverse, their derivatives), each with its own
  ``constraintDynamics`` anchor, and Pinocchio's ``aba`` / ``computeABADerivatives`` [``cc_*``, ``pin_aba*``];
- :mod:`.mechanism_cases`: a loaded mechanism (the example five-bar file) in closed loop, one
  control period against ``constraintDynamics`` on it, and Monte-Carlo runs on the joblib and Dask
  backends [``mech_*``];
- :mod:`.startup_cases`: wall time of a fresh ``ppm-pin -h`` and ``ppm-pin info`` process, and of a
  process importing only numpy, Pinocchio and scipy.linalg (the floor) [``startup_*``].

The data model (:class:`~.core.Case`, :class:`~.core.Check`, ...) is :mod:`.core`.
"""

from __future__ import annotations

from . import (
    harness_cases,
    mechanism_cases,
    mujoco_cases,
)
from .cases_closed_chain import _LIMITED_BY, _closed_chain_cases
from .cases_derivatives import _derivative_cases
from .closed_form_cases import (
    _derived_checked_forward_one,
    _derived_checked_inverse_one,
    _derived_checked_one,
    _derived_fast_one,
    _derived_forward_vectorised,
    _derived_inverse_vectorised,
    _derived_vectorised,
)
from .core import ANCHOR, Case, Target, _ratio_target
from .generated_c_cases import _c_batched, _c_one
from .reference_cases import (
    _constraint_dynamics,
    _reference_dynamics,
    _reference_forward,
    _reference_inverse,
    _reference_mass_bias,
)
from .simulation_cases import _simulation_closed_form, _simulation_pinocchio
from .startup_cases import startup_cases

__all__ = ["default_cases"]

SINGLE_STATE_LIMITED_BY = (
    "one C call of the compiled module (METH_FASTCALL: exact-ndarray, float64 and shape tests, the range "
    "and finiteness tests, ~25 flops, np.empty per result array: ~0.35 us under load) behind the Python "
    "method (attribute look-ups and the call: ~0.4 us); the *_numpy rows are the generated Python frame "
    "(~0.85 us of arithmetic, ~1.2 us of checks, ~0.4 us per result array)"
)
"""What bounds the checked single-state rows (measured step by step with timeit on the generated code)."""


def default_cases() -> list[Case]:
    """Every benchmark row, anchor first."""
    return [
        Case(
            ANCHOR,
            "pin.constraintDynamics, closed chain (anchor)",
            "call",
            _constraint_dynamics,
        ),
        Case(
            "reference_mass_matrix_bias",
            "ReferenceModel mass_matrix + bias (two calls)",
            "state",
            _reference_mass_bias,
        ),
        Case(
            "reference_dynamics",
            "ReferenceModel dynamics (M and C, one pass)",
            "state",
            _reference_dynamics,
            target=_ratio_target(3.0, "constraintDynamics", _LIMITED_BY),
        ),
        Case(
            "reference_forward_dynamics",
            "ReferenceModel forward_dynamics",
            "state",
            _reference_forward,
            target=_ratio_target(2.0, "constraintDynamics", _LIMITED_BY),
        ),
        Case(
            "reference_inverse_dynamics",
            "ReferenceModel inverse_dynamics",
            "state",
            _reference_inverse,
            target=_ratio_target(2.0, "constraintDynamics", _LIMITED_BY),
        ),
        Case(
            "derived_fast_one_state",
            "derived closed form, one state from Python (fast_dynamics)",
            "state",
            _derived_fast_one,
            target=Target(2_000.0, "< 2 us per state", "Python call overhead of the math-module kernel"),
        ),
        Case(
            "derived_checked_one_state",
            "derived closed form, one state, checked dynamics()",
            "state",
            _derived_checked_one,
            target=Target(2_000.0, "< 2 us per state", SINGLE_STATE_LIMITED_BY + "; two result arrays"),
        ),
        Case(
            "derived_checked_one_state_numpy",
            "derived closed form, one state, checked dynamics(), numpy/math path (compiled off)",
            "state",
            lambda ctx: _derived_checked_one(ctx, numpy=True),
        ),
        Case(
            "derived_checked_forward_one_state",
            "derived closed form, one state, checked forward_dynamics()",
            "state",
            _derived_checked_forward_one,
            target=Target(2_000.0, "< 2 us per state", SINGLE_STATE_LIMITED_BY),
        ),
        Case(
            "derived_checked_forward_one_state_numpy",
            "derived closed form, one state, checked forward_dynamics(), numpy/math path (compiled off)",
            "state",
            lambda ctx: _derived_checked_forward_one(ctx, numpy=True),
        ),
        Case(
            "derived_checked_inverse_one_state",
            "derived closed form, one state, checked inverse_dynamics()",
            "state",
            _derived_checked_inverse_one,
            target=Target(2_000.0, "< 2 us per state", SINGLE_STATE_LIMITED_BY),
        ),
        Case(
            "derived_vectorised",
            "derived closed form, vectorised dynamics()",
            "state",
            _derived_vectorised,
            target=Target(
                20.0,
                "< 20 ns per state",
                "one C loop of the compiled module: per state ~12 flops and one division, the position and "
                "finiteness tests of the inputs and the 6 results, 6 stores into two fresh arrays; the "
                "numpy row: 16 ufunc calls per block of 16384 states, the input screen, the finiteness",
            ),
        ),
        Case(
            "derived_vectorised_numpy",
            "derived closed form, vectorised dynamics(), numpy/math path (compiled off)",
            "state",
            lambda ctx: _derived_vectorised(ctx, numpy=True),
        ),
        Case(
            "derived_forward_vectorised",
            "derived closed form, vectorised forward_dynamics()",
            "state",
            _derived_forward_vectorised,
            target=Target(
                20.0,
                "< 20 ns per state",
                "one C loop of the compiled module: per state ~25 flops and two dependent divisions (z, "
                "1/det M), the tests of the 6 inputs and 2 results (~4 ns); the numpy row: 26 ufunc calls "
                "per block of 16384 states (~0.5 ns per call and state), the input screen (~2.8 ns)",
            ),
        ),
        Case(
            "derived_forward_vectorised_numpy",
            "derived closed form, vectorised forward_dynamics(), numpy/math path (compiled off)",
            "state",
            lambda ctx: _derived_forward_vectorised(ctx, numpy=True),
        ),
        Case(
            "derived_inverse_vectorised",
            "derived closed form, vectorised inverse_dynamics()",
            "state",
            _derived_inverse_vectorised,
        ),
        *_derivative_cases(),
        Case("c_one_call", "generated C via ctypes, one call per state", "state", _c_one),
        Case("c_batched", "generated C via ctypes, batched", "state", _c_batched),
        Case(
            "harness_cold",
            "validation harness, reference evaluated (cold cache)",
            "run",
            lambda ctx: harness_cases.harness(ctx, cold=True),
            heavy=True,
            target=Target(1.5e9, "< 1.5 s per 1e5 states (one process)", "the reference dynamics per state"),
        ),
        Case(
            "harness_warm",
            "validation harness, reference cached (warm)",
            "run",
            lambda ctx: harness_cases.harness(ctx, cold=False),
            heavy=True,
        ),
        Case(
            "simulation_pinocchio",
            "paper protocol closed loop, Pinocchio plant",
            "run",
            _simulation_pinocchio,
            heavy=True,
            target=Target(
                0.3e9,
                "< 0.3 s wall (0.2 s at 20 kHz)",
                "the plant's C++ work (16 000 forward dynamics with warm-started assembly, ~1.2 "
                "constraintDynamics each, in 400 calls of one control period each) and the loop's "
                "Python per control sample (the eq. (18) controller on the closed-form model, the encoder, "
                "the closure-gap record): see the stage-by-stage row",
            ),
        ),
        Case(
            "simulation_pinocchio_stages",
            "paper protocol closed loop, Pinocchio plant, stage by stage (one core call per RK4 stage)",
            "run",
            lambda ctx: _simulation_pinocchio(ctx, stages=True),
            heavy=True,
        ),
        Case(
            "simulation_closed_form",
            "paper protocol closed loop, closed-form plant",
            "run",
            _simulation_closed_form,
            heavy=True,
        ),
        Case(
            "mujoco_default",
            "MuJoCo mj_forward, default solref/solimp",
            "call",
            lambda ctx: mujoco_cases.mujoco(ctx, stiffest=False),
        ),
        Case(
            "mujoco_stiffest",
            "MuJoCo mj_forward, stiffest solref/solimp",
            "call",
            lambda ctx: mujoco_cases.mujoco(ctx, stiffest=True),
        ),
        *_closed_chain_cases(),
        *mechanism_cases.mechanism_cases(),
        *startup_cases(),
    ]
