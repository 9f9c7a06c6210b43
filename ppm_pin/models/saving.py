"""``ppm_pin.save``: write a loaded mechanism as URDF+ or MJCF, the inverse of :func:`ppm_pin.load`.

A :class:`~ppm_pin.models.closed_chain.ClosedChainModel` is written from the description it
computes with (:func:`_description_of`): its tree (with any ball joint whose spin is idle already
rewritten as three revolute joints, as the model evaluates it), closures, couplings, actuated
joints, the joint springs and dampers it applies and its armature. The writers are
:mod:`ppm_pin.description.writers` (what each format writes and refuses is listed there and in
``docs/formats.md``).

What a file cannot hold is not written: the reference configuration (a reloaded model searches
its own closed reference from the file's zero pose, :meth:`ClosedChainModel.from_description`)
and the idle joints (chosen again by the mobility analysis). A passive model (no actuated joint)
is written without actuation, so it reloads passive.
"""

from __future__ import annotations

from pathlib import Path

from ..description.mechanism import MechanismDescription
from ..description.writers import write_description
from ..errors import ArgumentTypeError
from .closed_chain import ClosedChainModel

__all__ = ["save"]


def _description_of(model: ClosedChainModel) -> MechanismDescription:
    """The description ``model`` computes with (tree, closures, couplings, actuation, joint dynamics)."""
    if not isinstance(model, ClosedChainModel):
        raise ArgumentTypeError(f"expected a ClosedChainModel, got {type(model).__name__} {model!r:.80}")
    root = model.floating_base
    return MechanismDescription(
        model=model.model,
        closures=model.closures,
        couplings=model.couplings,
        actuated_joints=tuple(model.actuated_joints) or None,
        independent_joints=tuple(j for j in model.independent_joints if j != root),
        joint_dynamics=dict(model.joint_dynamics),
        q_reference=model.q_reference,
        format="model",
    )


def save(model, path, format: str | None = None, *, overwrite: bool = False, **options) -> Path:
    """Write a loaded mechanism to ``path`` as URDF+ or MJCF; ``ppm_pin.load(path)`` reads it back.

    Args:
        model: A :class:`ClosedChainModel` (e.g. from :func:`ppm_pin.load`) or a
            :class:`~ppm_pin.description.mechanism.MechanismDescription`.
        path: The file to write.
        format: ``"urdf+"`` or ``"mjcf"``; default from the suffix (``.urdf`` -> URDF+,
            ``.xml`` / ``.mjcf`` -> MJCF).
        overwrite: Replace an existing file (default: refuse it with
            :class:`~ppm_pin.errors.OutputExistsError`).
        **options: MJCF only: ``solref``, ``solimp`` (of every equality constraint) and
            ``timestep`` (see :func:`ppm_pin.description.writers.mjcf_string`).

    Returns:
        The path written.

    Raises:
        ArgumentTypeError: ``model`` is neither a model nor a description.
        DescriptionError: an unknown format or suffix, and what the format cannot express (a
            ball joint or a spring in URDF, a planar joint anywhere, ...), naming it.
        OutputExistsError: ``path`` exists and ``overwrite`` is False.
        OutputPathError: a path that cannot be written (a directory, a missing folder).

    Example:
        >>> import ppm_pin
        >>> model = ppm_pin.load(ppm_pin.example_file())  # doctest: +SKIP
        >>> ppm_pin.save(model, "five_bar.xml")  # doctest: +SKIP
    """
    if isinstance(model, MechanismDescription):
        desc = model
    elif isinstance(model, ClosedChainModel):
        desc = _description_of(model)
    else:
        raise ArgumentTypeError(
            f"save takes a ClosedChainModel (from ppm_pin.load) or a MechanismDescription, got "
            f"{type(model).__name__} {model!r:.80}"
        )
    if not isinstance(overwrite, bool):
        raise ArgumentTypeError(f"overwrite must be True or False, got {overwrite!r}")
    return write_description(desc, path, format=format, overwrite=overwrite, **options)
