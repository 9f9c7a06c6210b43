"""Robot FILE arguments shared by the commands: ``FILE``, ``--actuated``, ``--floating-base``, ``--model SPEC``.

Every command that takes a robot file (``info``, ``view``, ``validate``, ``simulate``,
``montecarlo``, ``bench``) reads it the same way, through :func:`_load_file`.
"""

from __future__ import annotations

import argparse

from .arguments import UsageError, model_name

__all__ = ["load_options"]


def _add_file_arguments(p: argparse.ArgumentParser, what: str) -> None:
    """``FILE`` (any robot file ``ppm_pin.load`` reads), ``--actuated`` and ``--floating-base``."""
    p.add_argument(
        "file",
        nargs="?",
        default=None,
        metavar="FILE",
        help=f"a robot file (URDF+, URDF + robot.yaml, onshape URDF, MJCF): {what}",
    )
    _add_load_options(p, "FILE")


def _add_load_options(p: argparse.ArgumentParser, of: str) -> None:
    """``--actuated`` and ``--floating-base``: the options of ``ppm_pin.load`` for the robot file ``of``."""
    p.add_argument("--actuated", nargs="+", default=None, metavar="JOINT", help=f"actuated joints of {of}")
    p.add_argument(
        "--floating-base", action="store_true", help=f"{of} is a URDF of a floating robot (free-flyer root)"
    )


def _given_load_options(args: argparse.Namespace) -> list[str]:
    """The ``ppm_pin.load`` options given on the command line (refused without a robot file)."""
    return [f for f, v in (("--actuated", args.actuated), ("--floating-base", args.floating_base)) if v]


def load_options(args: argparse.Namespace) -> dict:
    """Options of ``ppm_pin.load`` from ``--actuated`` and ``--floating-base``."""
    out: dict = {}
    if args.actuated:
        out["actuated"] = list(args.actuated)
    if args.floating_base:
        out["floating_base"] = True
    return out


def _refuse_file_options(args: argparse.Namespace, paper_only: dict) -> None:
    """Options of the paper's robot refused with a FILE, and FILE options refused without one."""
    if args.file is None:
        given = _given_load_options(args)
        if given:
            raise UsageError(f"{', '.join(given)}: allowed only with a FILE")
        return
    given = [flag for flag, value in paper_only.items() if value]
    if given:
        raise UsageError(f"{', '.join(given)}: apply to the paper's robot, not to a FILE ({args.file})")


def _load_file(path: str, args: argparse.Namespace):
    """``ppm_pin.load(path)`` with ``--actuated`` / ``--floating-base``; a missing actuation says the flag."""
    from ..errors import DescriptionError
    from ..models.loader import load

    try:
        return load(path, **load_options(args))
    except DescriptionError as exc:
        if args.actuated is None and "no actuated joints" in str(exc):
            raise DescriptionError(f"{exc} (on the command line: --actuated JOINT [JOINT ...])") from exc
        raise


def _checked_file(args: argparse.Namespace, flag: str) -> str | None:
    """The robot file of ``flag`` (checked to exist), refusing the file options without it."""
    path = getattr(args, flag.lstrip("-").replace("-", "_"))
    if path is None:
        given = _given_load_options(args)
        if given:
            raise UsageError(f"{', '.join(given)}: allowed only with {flag} FILE")
        return None
    from pathlib import Path

    if not Path(path).exists():
        raise UsageError(f"{flag} {path}: no such file")
    return path


def _model_or_spec(choices):
    """An argparse type: a built-in model name, or a user's model ``PATH.py:NAME`` / ``MODULE:NAME``."""
    builtin = model_name(choices)

    def parse(text: str) -> str:
        from .user_model import _is_model_spec

        if text not in choices and _is_model_spec(text):
            return text
        try:
            return builtin(text)
        except argparse.ArgumentTypeError as exc:
            raise argparse.ArgumentTypeError(
                f"{exc}, or PATH.py:NAME / MODULE:NAME of your own model"
            ) from None

    parse.__name__ = "model"
    return parse
