"""The compiled closed-chain core as the front uses it: its tolerances, its evaluators built and
boxed, the states it takes, and its failures turned into the package's typed errors.

The core (:mod:`ppm_pin.models._chain`, C++ in ``cpp/chain``) does every evaluation of a
:class:`~ppm_pin.models.closed_chain.ClosedChainModel`; this module is the only one besides the
mobility analysis that talks to it:

- :func:`compiled_chain`: the immutable ``ChainModel`` of a tree, its closures, couplings and
  springs with given independent joints; :func:`chain_data`: a new ``ChainData`` of it (one
  evaluator's workspace: Pinocchio's Data, the work arrays, the warm start of the assembly, the
  last failure) with the model's input box;
- :func:`checked_states`: user inputs checked, broadcast and flattened to what the core reads;
  :func:`shaped`: the core's flat outputs back in the inputs' leading shape;
- :func:`failure_error`, :func:`full_state_failure_error`: the typed error of a state the core
  did not finish (:class:`Failure`), with the numbers it returned (which state, the smallest
  singular value, the residual); :func:`_is_bad_input`: a failure the checked route names better.

The hot single-state path (``ClosedChainModel._fast``) calls the ``ChainData`` directly and
comes here only when the core fails.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .._arrays import as_state_array, broadcast_states
from ..errors import (
    AssemblyError,
    DescriptionError,
    InputShapeError,
    ModelEvaluationError,
    SingularConfigurationError,
)
from . import _chain

__all__ = [
    "ASSEMBLY_TOLERANCE",
    "SINGULARITY_TOLERANCE",
    "WARM_START_RADIUS",
    "Failure",
    "chain_data",
    "checked_states",
    "compiled_chain",
    "failure_error",
    "full_state_failure_error",
    "shaped",
]

ASSEMBLY_TOLERANCE: float = _chain.ASSEMBLY_TOLERANCE
"""Closure residual [m] at which assembly stops: 2-norm over all rows, angle rows times the length scale."""
SINGULARITY_TOLERANCE: float = _chain.SINGULARITY_TOLERANCE
"""Smallest allowed singular value of the dimensionless dependent closure Jacobian ``W_r K_D W_c``.

The drift ``s`` (and so ``C_u``) is solved through ``K_D`` twice (velocities, then
accelerations), so its round-off grows like ``eps / sigma^2`` relative to the velocity
scale: measured on the paper's manipulator near its folded pose (``d3 - d1 -> 0``), ``C``
was off by 1e-5 relative at ``sigma = 7e-4`` and by 280 % at ``7e-5``. At ``1e-3`` the bound
is ``~2e-10``; the paper's actuator box stays above 0.14."""
WARM_START_RADIUS: float = _chain.WARM_START_RADIUS
"""Largest change of the independent coordinates (angles [rad], lengths divided by the length
scale) for which assembly starts from the previous solution instead of the reference."""

Failure = _chain.Failure
"""What the core raises for a state it did not finish; ``args``: status, state index, coordinate
index, sigma, residual, value, message, the coordinates of an RK4 stage outside the box."""

_STATUS = _chain.STATUS
_NOT_CLOSED = _STATUS["not closed"]
_SINGULAR = _STATUS["singular"]
_BAD_QUATERNION = _STATUS["bad quaternion"]
_NOT_PD = _STATUS["mass matrix not positive definite"]
_NOT_FINITE = _STATUS["not finite"]
_OUT_OF_BOX = _STATUS["outside the input box"]
_BAD_INPUT = _STATUS["bad input"]


def compiled_chain(
    model,
    closure_specs: list,
    coupling_specs: list,
    spring_specs: list,
    independent: list[int],
    q_reference: np.ndarray,
    warm_start: bool,
    name: str,
):
    """The compiled ``ChainModel`` of this tree and closures with these independent joints (immutable:
    threads share it; each evaluates with its own :func:`chain_data`).

    ``warm_start``: whether the assembly of a ``ChainData`` of it starts from that data's previous
    solution (a history-free model when False: each call starts from its own guess).

    Raises:
        DescriptionError: the core refuses the mechanism (its message, after ``name``).
    """
    try:
        cm = _chain.ChainModel(
            model,
            closure_specs,
            coupling_specs,
            spring_specs,
            independent,
            np.ascontiguousarray(q_reference, dtype=float),
            bool(warm_start),
        )
    except ValueError as exc:
        raise DescriptionError(f"{name}: {exc}") from exc
    return cm


def chain_data(cm, box: tuple[np.ndarray, np.ndarray] | None = None):
    """A new ``ChainData`` of the compiled model ``cm`` that checks the box ``(lower, upper)`` on ``x``
    (None: no box)."""
    data = _chain.ChainData(cm)
    if box is not None:
        data.set_box(*(np.ascontiguousarray(b, dtype=float) for b in box))
    return data


def checked_states(arrays, names: Sequence[str], sizes: Sequence[int]):
    """The checked, broadcast states of ``arrays``: ``(lead shape, flat (n, k) float64 C-contiguous arrays)``.

    ``lead`` is None for one state (the flat arrays are then ``(k,)``)."""
    checked = [as_state_array(a, n, k) for a, n, k in zip(arrays, names, sizes)]
    if all(a.ndim == 1 for a in checked):
        return None, [np.ascontiguousarray(a, dtype=float) for a in checked]
    states = broadcast_states(*checked, names=tuple(names))
    lead = states[0].shape[:-1]
    return lead, [np.ascontiguousarray(a.reshape(-1, a.shape[-1]), dtype=float) for a in states]


def shaped(out, lead):
    """The core's outputs ``out`` (an array or a tuple of them) with the leading shape ``lead`` of the inputs."""
    if lead is None or (len(lead) == 1):
        return out
    if isinstance(out, tuple):
        return tuple(o.reshape(lead + o.shape[1:]) for o in out)
    return out.reshape(lead + out.shape[1:])


def _is_bad_input(failure) -> bool:
    """True for a failure on an input the core does not take (the checked route names the value)."""
    return failure.args[0] == _BAD_INPUT


def _singular_message(where: str, dependent: Sequence[str], sigma: float) -> str:
    return (
        f"{where}: singular configuration, the closures do not determine the dependent joints "
        f"{list(dependent)} (smallest singular value of the scaled closure Jacobian "
        f"{sigma:.3e} < {SINGULARITY_TOLERANCE:g})"
    )


def failure_error(
    failure,
    flat: list[np.ndarray],
    names: Sequence[str],
    *,
    model_name: str,
    nx: int,
    x_name: str,
    dependent: Callable[[], Sequence[str]],
    out_of_box: Callable[[np.ndarray, str], Exception],
) -> Exception:
    """The typed error of a state the core did not finish.

    Args:
        failure: The core's :class:`Failure`.
        flat: The flat states the core was given, in the order of ``names``.
        names: Their names (the first is the independent configuration, when it is one).
        model_name: The model's name, for messages.
        nx: The size of the independent configuration.
        x_name: Its name in messages (``q``).
        dependent: The dependent joints' names (asked only for a singular state).
        out_of_box: The error of a state outside the model's input box.
    """
    status, index, _, sigma, residual, value, message, stage = failure.args
    state = {n: (a if a.ndim == 1 else a[max(index, 0)]) for n, a in zip(names, flat)}
    x = state.get(names[0]) if names else None
    if stage:  # an RK4 stage left the box: that stage's coordinates
        x = np.array(stage)
    where = f"{x_name}={x.tolist()}" if x is not None and x.size == nx else f"state {index}"
    if status == _NOT_CLOSED:
        return AssemblyError(
            f"assemble({where}): closure did not converge (residual {residual:.3e} m after "
            f"{_chain.MAX_NEWTON_STEPS} Newton and {_chain.MAX_DAMPED_STEPS} damped Newton steps); the loop "
            "cannot close at this state"
        )
    if status == _SINGULAR:
        return SingularConfigurationError(_singular_message(where, dependent(), sigma))
    if status == _BAD_QUATERNION:
        return InputShapeError(
            f"the root orientation x[3:7] = {x[3:7].tolist() if x is not None else '?'} must be a unit "
            f"quaternion (x, y, z, w); its norm is {value:.9g}"
        )
    if status == _NOT_PD:
        return SingularConfigurationError(f"{where}: the reduced mass matrix is not positive definite")
    if status == _OUT_OF_BOX and x is not None:
        return out_of_box(np.atleast_1d(x), names[0])
    if status == _NOT_FINITE:
        at = ", ".join(f"{k} = {v.tolist()}" for k, v in state.items())
        return ModelEvaluationError(
            f"{model_name}: result is not finite at state {max(index, 0)} ({at}) although the inputs are: the "
            "values overflow float64 (check their magnitudes and units)"
        )
    if status == _BAD_INPUT:
        for n, a in state.items():  # the checked route raises for a non-finite value first
            as_state_array(a, n, a.shape[-1])
    return ModelEvaluationError(f"{model_name}: {message} at {where}")


def full_state_failure_error(failure, q: np.ndarray, v: np.ndarray, **context) -> Exception:
    """:func:`failure_error` of the full tree state ``(q, v)``; a singular one is named by its ``q``.

    ``context``: the keyword arguments of :func:`failure_error`."""
    if failure.args[0] == _SINGULAR:
        where = f"q={q.tolist()}"
        return SingularConfigurationError(_singular_message(where, context["dependent"](), failure.args[3]))
    return failure_error(failure, [q, v], ("q", "v"), **context)
