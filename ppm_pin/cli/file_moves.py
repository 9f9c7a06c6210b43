"""Moves of a robot FILE on the command line: the shared options of ``simulate FILE`` and ``view FILE``.

``--to JOINT=VALUE ...`` (a value in the coordinate's unit, rad or m, or with a ``deg``, ``mm``
or ``um`` suffix) or ``--frame NAME --to-xyz X Y Z`` (metres, world frame) define the goal;
the start is the mechanism's reference configuration. The controller model is the file's own
Pinocchio model (an independent load, validated against the plant) or the user's
``--model PATH.py:NAME``, validated with :func:`~ppm_pin.validation.validate`; only
a model that passes (or is overridden with a reason) drives the controller.
"""

from __future__ import annotations

import argparse
import math
import re

from .arguments import UsageError, real
from .common import log

__all__: list[str] = []

DEFAULT_FILE_DURATION = 0.2
"""Duration [s] of a move of a FILE when ``--duration-ms`` is not given."""

_UNITS = {"": 1.0, "rad": 1.0, "m": 1.0, "deg": math.pi / 180.0, "mm": 1e-3, "um": 1e-6, "mrad": 1e-3}
_TARGET = re.compile(r"^\s*([^=\s]+)\s*=\s*([-+0-9.eE]+)\s*([a-z]*)\s*$")


def _add_move_arguments(p: argparse.ArgumentParser, paper_ms: float | None = None) -> None:
    """``--duration-ms`` [ms], > 0, and ``--to``, ``--frame``, ``--to-xyz`` (with a FILE only).

    ``paper_ms``: the move's duration for the paper's robot when the command also moves it
    (None: ``--duration-ms`` is for a FILE only).
    """
    file_ms = f"{DEFAULT_FILE_DURATION * 1e3:g}"
    p.add_argument(
        "--duration-ms",
        type=real("ms", 0.0, strict=True),
        default=None,
        help=f"with FILE: move duration [ms] (default {file_ms})"
        if paper_ms is None
        else f"move duration [ms] (default {paper_ms:g}; with FILE {file_ms})",
    )
    p.add_argument(
        "--to",
        nargs="+",
        default=None,
        metavar="JOINT=VALUE",
        help="with FILE: the goal of independent coordinates, in rad or m (or with a deg, mm, um suffix); "
        "the others stay at the reference",
    )
    p.add_argument(
        "--frame",
        default=None,
        metavar="NAME",
        help="with FILE: a frame (the end effector) to move with --to-xyz and to measure",
    )
    p.add_argument(
        "--to-xyz",
        nargs=3,
        type=real("m"),
        default=None,
        metavar=("X", "Y", "Z"),
        help="with FILE and --frame: the frame's goal position [m], solved through the closed chain",
    )


def _parse_targets(items, chain) -> dict[str, float]:
    """``["hip_a=0.3", "slide=12mm"]`` -> ``{"hip_a": 0.3, "slide": 0.012}``; unknown names refused."""
    names = tuple(chain.coordinates)
    linear = dict(zip(names, chain.linear_coordinates))
    out: dict[str, float] = {}
    for item in items:
        m = _TARGET.match(item)
        if m is None:
            raise UsageError(f"--to {item}: allowed: JOINT=VALUE (e.g. {names[0]}=0.3 or {names[0]}=20deg)")
        name, value, unit = m.group(1), m.group(2), m.group(3)
        if name not in names:
            raise UsageError(
                f"--to {item}: {name!r} is not an independent coordinate; they are {list(names)}"
            )
        if unit not in _UNITS:
            raise UsageError(f"--to {item}: unknown unit {unit!r}; allowed: {sorted(k for k in _UNITS if k)}")
        if unit and (unit in ("deg", "rad", "mrad")) == linear[name]:
            kind = "a length" if linear[name] else "an angle"
            raise UsageError(f"--to {item}: {name} is {kind}; {unit!r} is not its unit")
        try:
            v = float(value) * _UNITS[unit]
        except ValueError:
            raise UsageError(f"--to {item}: {value!r} is not a number") from None
        if not math.isfinite(v):
            raise UsageError(f"--to {item}: the value must be finite")
        if name in out:
            raise UsageError(f"--to: {name} is given twice")
        out[name] = v
    return out


def _file_trajectory(args: argparse.Namespace, chain):
    """The move of ``chain`` the options ask for: ``--to`` or ``--frame`` with ``--to-xyz``."""
    from ..control.moves import frame_move, joint_move

    duration = DEFAULT_FILE_DURATION if args.duration_ms is None else args.duration_ms * 1e-3
    if args.to_xyz is not None and args.frame is None:
        raise UsageError("--to-xyz: needs --frame NAME (the frame to move there)")
    if args.to is not None and args.to_xyz is not None:
        raise UsageError("--to and --to-xyz: give one goal, coordinates or a frame position")
    if args.to_xyz is not None:
        return frame_move(chain, args.frame, args.to_xyz, duration)
    if args.to is None:
        raise UsageError(
            f"with FILE give the goal: --to JOINT=VALUE ... (coordinates {list(chain.coordinates)}) or "
            "--frame NAME --to-xyz X Y Z"
        )
    return joint_move(chain, _parse_targets(args.to, chain), duration)


def _clear_file_model(args: argparse.Namespace, plant, file: str, *, model: str | None, override: str | None):
    """The controller model of a FILE's run, validated against ``plant`` and through the gate.

    ``model``: None or ``"reference"`` (the file's own model, loaded again: its own object and
    caches, validated like any other) or a user's ``PATH.py:NAME``; ``override``: the reason to
    run a model that fails. Returns ``(approval, report)``.
    """
    from ..errors import PPMError, UnvalidatedModelError
    from ..validation import approve, validate
    from ..validation import override as let_through
    from .user_model import _is_model_spec, _load_user_model

    spec = model
    if spec in (None, "reference"):
        from .robot_files import _load_file

        candidate = _load_file(file, args)
        candidate.name = f"{file} (its own Pinocchio model)"
    elif _is_model_spec(spec):
        candidate = _load_user_model(spec)
    else:
        raise UsageError(
            f"--model {spec}: with FILE the controller model is 'reference' (the file's own) or your own "
            "PATH.py:NAME / MODULE:NAME; the other built-in models are the paper's robot's"
        )
    try:
        report = validate(candidate, plant, seed=getattr(args, "seed", 0))
    except PPMError:
        raise
    except Exception as exc:
        shown = "the controller model" if spec is None else f"--model {spec}"
        raise UsageError(
            f"{shown}: evaluating it at states of {file} raised {type(exc).__name__}: {exc}"
        ) from exc
    if report.passed:
        return approve(candidate, report), report
    failed = ", ".join(report.failed_entries) or "motion"
    if override:
        return let_through(candidate, f"failed validation against {file} ({failed}); {override}"), report
    raise UnvalidatedModelError(
        f"--model {spec} failed validation against {file} (entries {failed}); run `ppm-pin validate {file} "
        f"--model {spec}` for the diagnosis, or --override REASON to run it anyway"
    )


def log_move(trajectory, chain) -> None:
    goal = ", ".join(f"{n}={v:.6g}" for n, v in zip(chain.coordinates, trajectory.q1))
    log.info(
        "move of %s to %s in %g ms", getattr(chain, "name", "the mechanism"), goal, 1e3 * trajectory.duration
    )
