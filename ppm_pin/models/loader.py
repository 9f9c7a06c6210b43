"""``ppm_pin.load``: a closed-chain model from any supported robot file, in one call.

:func:`load` reads the file with
:func:`~ppm_pin.description.reader.read_description` (URDF+, URDF + YAML
closure list, onshape-to-robot URDF, MJCF, legacy ``<loop>`` URDF) and builds
a :class:`~ppm_pin.models.closed_chain.ClosedChainModel` from the
description. Actuated joints come from ``actuated=``, else from the file where
its format says (``<transmission>``, ``name_mot``, ``<actuator>``; URDF+
``independent`` joints when no transmission is given). A file with no actuation
information at all loads as a **passive** mechanism: no actuated joint, every
independent coordinate idle, chosen by the mobility analysis
(:func:`~ppm_pin.models.mobility._select_idle`: a column-pivoted QR of the scaled
closure Jacobian at the closed reference configuration, rank tolerance
:data:`~ppm_pin.models.mobility.RANK_RTOL` relative to the largest singular value;
the columns the pivoting leaves last become the independent coordinates).

What the reader kept although the file is not quite right (an inertia that no
rigid body has) is issued as a Python warning (:class:`~ppm_pin.description.mechanism.InertiaWarning`),
logged and listed on the model (``model.warnings``); ``strict_inertia=True``
refuses it instead.
"""

from __future__ import annotations

import dataclasses
import logging
import warnings
from typing import Any

from ..description.mechanism import (
    InertiaWarning,
    MechanismDescription,
    check_configuration,
    check_joint_names,
)
from ..description.reader import read_description
from ..errors import DescriptionError
from .closed_chain import ClosedChainModel

__all__ = ["load", "model_from_description"]

_log = logging.getLogger(__name__)

_JOINT_DYNAMICS_POLICIES = ("refuse", "ignore")
"""What :func:`load` does with joint springs, dampers and friction the model cannot honour."""

_HOW_TO_ACTUATE = {
    "urdf": "<transmission> elements",
    "urdf+": '<transmission> elements or independent="true" joints',
    "urdf+yaml": "name_mot in the YAML file",
    "onshape": "nothing (onshape-to-robot URDFs carry no actuation)",
    "mjcf": "<actuator> elements with joint=...",
}


def _actuated(desc: MechanismDescription, actuated) -> tuple[str, ...]:
    names: tuple[str, ...] | None
    model: Any = desc.model  # a pinocchio.Model (no type information)
    joints = list(model.names[1:])
    if actuated is not None:
        names = check_joint_names(actuated, "actuated")
    elif desc.actuated_joints:
        names = desc.actuated_joints
    elif desc.independent_joints is None:
        _log.info(
            "%s (%s) declares no actuation (read from %s): a passive mechanism, its independent "
            "coordinates chosen from the closure Jacobian; pass actuated=[...] to choose them",
            desc.source or "the description",
            desc.format,
            _HOW_TO_ACTUATE.get(desc.format, "the file"),
        )
        return ()
    else:
        names = desc.independent_joints
    if not names:
        raise DescriptionError(
            f"{desc.source or 'the description'} ({desc.format}) declares no actuated joints (read from "
            f"{_HOW_TO_ACTUATE.get(desc.format, 'the file')}); pass actuated=[...] with joints from {joints}"
        )
    for name in names:
        if name not in joints:
            raise DescriptionError(f"actuated joint {name!r} is not in the model; joints are {joints}")
    return tuple(names)


def model_from_description(
    desc: MechanismDescription,
    *,
    actuated=None,
    q_reference=None,
    joint_dynamics: str = "refuse",
) -> ClosedChainModel:
    """A :class:`ClosedChainModel` from a description (see :func:`load` for the arguments)."""
    if not isinstance(desc, MechanismDescription):
        raise DescriptionError(f"expected a MechanismDescription, got {type(desc).__name__}")
    if joint_dynamics not in _JOINT_DYNAMICS_POLICIES:
        raise DescriptionError(f"joint_dynamics={joint_dynamics!r}; allowed: {_JOINT_DYNAMICS_POLICIES}")
    names = _actuated(desc, actuated)
    q_ref = desc.q_reference if q_reference is None else check_configuration(desc.model, q_reference)
    passive = {k: v for k, v in desc.joint_dynamics.items() if v.stiffness or v.damping or v.friction}
    if passive and joint_dynamics == "ignore":
        _log.warning(
            "ignoring joint springs, dampers and friction of %s (joint_dynamics='ignore')", sorted(passive)
        )
        kept = {
            k: dataclasses.replace(v, stiffness=0.0, damping=0.0, friction=0.0)
            for k, v in desc.joint_dynamics.items()
        }
        desc = dataclasses.replace(desc, joint_dynamics={k: v for k, v in kept.items() if not v.is_zero})
        passive = {}
    for text in desc.warnings:  # DEBUG: where warnings are captured (the CLI) the warning is the log line
        _log.debug("%s", text)
        warnings.warn(text, InertiaWarning, stacklevel=3)
    model = ClosedChainModel.from_description(desc, actuated=names, q_reference=q_ref)
    model.warnings = desc.warnings
    return model


def load(
    path,
    *,
    actuated=None,
    q_reference=None,
    format: str | None = None,
    joint_dynamics: str = "refuse",
    strict_inertia: bool = False,
    **options,
) -> ClosedChainModel:
    """Load a closed-chain robot file as a reduced-dynamics model.

    Args:
        path: The robot file: URDF+ (``.urdf``), URDF + ``robot.yaml``, an
            onshape-to-robot URDF, or MJCF (``.xml``).
        actuated: The actuated (independent) joints; default: those the file declares.
        q_reference: A full tree configuration near the wanted assembly branch
            (default: the file's, e.g. MJCF ``qpos0``, else the neutral one).
        format: Force a format (see :data:`ppm_pin.description.reader.FORMATS`).
        joint_dynamics: ``"refuse"`` (default) raises for springs, dampers and
            friction the model cannot apply; ``"ignore"`` drops them with a warning.
        strict_inertia: Refuse inertias that no rigid body has (a negative principal moment,
            ``I1 + I2 < I3``); default: keep them with an :class:`InertiaWarning`, listed in
            ``model.warnings``. Negative or non-finite masses are always refused.
        **options: Reader options: ``floating_base``, ``yaml``, ``closure_type``.

    Raises:
        DescriptionError: for any fault of the file or the arguments, naming it.

    Example:
        >>> import ppm_pin
        >>> from ppm_pin.paper.urdf import PAPER_URDF
        >>> model = ppm_pin.load(PAPER_URDF)  # doctest: +SKIP
    """
    desc = read_description(path, format=format, strict_inertia=strict_inertia, **options)
    return model_from_description(
        desc, actuated=actuated, q_reference=q_reference, joint_dynamics=joint_dynamics
    )
