"""``ppm-pin validate [FILE]``: a closed-form model against the Pinocchio reference (the paper's
robot, or a FILE's reduced dynamics for ``--model PATH.py:NAME``), diagnosed and reported;
exit code 1 when the model fails.
"""

from __future__ import annotations

import argparse
import math

from .arguments import UsageError, _add_n_states, real
from .common import _emit_json, _is_quiet, _json_target, _write_json_target, log
from .outputs import _OutputFolder
from .robot_files import (
    _add_load_options,
    _checked_file,
    _load_file,
    _model_or_spec,
)
from .terminal import _fraction_callback, _progress_bar


def _validation_model_choices():
    from ..paper.control.study import MODEL_CHOICES

    return MODEL_CHOICES


def add_validate(p: argparse.ArgumentParser) -> None:
    from ..paper.validation.harness import DEFAULT_TOLERANCE
    from ..validation.sampling import DEFAULT_A_MAX, DEFAULT_N_STATES, DEFAULT_V_MAX

    choices = _validation_model_choices()
    p.add_argument(
        "--model",
        type=_model_or_spec(choices),
        default="paper-printed",
        metavar="MODEL",
        help=f"one of {', '.join(choices)}: eqs. (8)-(14) as printed, the derived closed form, the Pinocchio "
        "reference itself, the printed model with only its row convention undone, or the harness's "
        "corrected printed model (default paper-printed; the older names paper and corrected are accepted); "
        "or your own model as PATH.py:NAME or MODULE:NAME (an object of the common model interface, or a "
        "function returning one: docs/byom.md)",
    )
    p.add_argument(
        "--reference",
        metavar="FILE",
        default=None,
        help="compare --model PATH.py:NAME with the reduced dynamics of this closed-chain robot file "
        "(URDF+, URDF + robot.yaml, onshape URDF, MJCF; any number of independent coordinates, idle ones "
        "and a floating base included) at states around its reference configuration, instead of the "
        "paper's robot (docs/byom.md)",
    )
    p.add_argument(
        "file",
        nargs="?",
        default=None,
        metavar="FILE",
        help="a robot file: the same as --reference FILE (validate FILE --model PATH.py:NAME)",
    )
    _add_load_options(p, "--reference FILE")
    p.add_argument(
        "--span",
        type=real("-", 0.0, strict=True, maximum=math.pi),
        default=None,
        help="with --reference: half-width of the sampled box around the file's reference coordinates "
        "[rad] (a length coordinate: this times the mechanism's length scale [m]; default 0.2)",
    )
    _add_n_states(p, DEFAULT_N_STATES, "states sampled", older="--states")
    p.add_argument(
        "--tol",
        type=real("-", 0.0, strict=True),
        default=DEFAULT_TOLERANCE,
        help=f"relative tolerance per entry [-] (default {DEFAULT_TOLERANCE:g})",
    )
    p.add_argument(
        "--v-max",
        type=real("m/s", 0.0, strict=True),
        default=DEFAULT_V_MAX,
        help=f"largest speed sampled per coordinate [m/s] (default {DEFAULT_V_MAX:g}: the paper's actuators; "
        "with --reference, of each independent coordinate, in rad/s for an angle)",
    )
    p.add_argument(
        "--a-max",
        type=real("m/s^2", 0.0, strict=True),
        default=DEFAULT_A_MAX,
        help=f"largest typical acceleration sampled per coordinate [m/s^2] (default {DEFAULT_A_MAX:g}; the "
        "effect of a model's error on accelerations and forces is measured at these; with --reference, "
        "rad/s^2 for an angle)",
    )


def _validate_against_file(args: argparse.Namespace, json_out) -> int:
    """``validate --reference FILE --model SPEC``: the user's model against the file's reduced dynamics."""
    import numpy as np

    from ..errors import PPMError
    from ..validation.sampling import DEFAULT_CHAIN_SPAN
    from ..validation.validator import validate
    from .user_model import _is_model_spec, _load_user_model

    if not _is_model_spec(args.model):
        raise UsageError(
            f"--model {args.model}: the built-in models are the paper's robot's (d1, d3); with --reference "
            "give your own model as PATH.py:NAME or MODULE:NAME"
        )
    reference_file = _checked_file(args, "--reference")
    assert reference_file is not None  # run_validate calls this only when --reference (or FILE) is given
    folder = None if args.output is None else _OutputFolder(args.output, "--output", args.force)
    candidate = _load_user_model(args.model)
    reference = _load_file(reference_file, args)
    reference.name = f"{reference_file} (ppm_pin.load)"
    joints = tuple(reference.independent_joints)
    declared = getattr(candidate, "coordinates", None)
    if declared is not None and tuple(declared) != joints:
        raise UsageError(
            f"--model {args.model}: its coordinates {list(declared)} do not match the independent coordinates "
            f"of --reference {reference_file}: {list(joints)} (in that order); choose the reference's "
            f"independent coordinates with --actuated JOINT [JOINT ...], e.g. --actuated {' '.join(declared)}"
        )
    from ..reports.chain_validation_report import slug

    name = slug(str(getattr(candidate, "name", type(candidate).__name__)))
    if folder is not None:
        folder.check([f"validation_{name}{s}" for s in (".md", ".json", "_entries.png")])
    span = DEFAULT_CHAIN_SPAN if args.span is None else args.span
    log.info("sampling %d states of %s around its reference coordinates", args.n_states, reference_file)
    try:
        report = validate(
            candidate,
            reference,
            n_states=args.n_states,
            tol=args.tol,
            seed=args.seed,
            span=span,
            v_max=args.v_max,
            a_max=args.a_max,
        )
    except PPMError:
        raise
    except Exception as exc:
        raise UsageError(
            f"--model {args.model}: evaluating it at states of --reference {reference_file} (q of size "
            f"{reference.nq}, v of size {reference.nv}: {list(joints)}) raised {type(exc).__name__}: {exc}"
        ) from exc
    if report.sample.dropped:
        log.warning(
            "%d of %d states left out (the loops do not close there, or singular)",
            report.sample.dropped,
            args.n_states,
        )
    written = {}
    if folder is not None:
        from ..reports.chain_validation_report import write_chain_report

        written = folder.write_with(lambda stage: write_chain_report(report, stage))
        for kind, path in written.items():
            log.info("wrote %s: %s", kind, path)
    from ..reports.chain_validation_report import format_chain_table

    table = format_chain_table(report)
    full = report.to_dict()
    data = {
        "model": args.model,
        "reference": reference_file,
        "coordinates": list(joints),
        "velocity_coordinates": list(report.coordinates),
        "nq": int(reference.nq),
        "nv": int(reference.nv),
        "nu": int(reference.nu),
        "passed": bool(report.passed),
        "n_states": len(report.sample.q),
        "dropped": report.sample.dropped,
        "span": span,
        "half_width": report.sample.half_width,
        "centre": report.sample.centre,
        "tol": args.tol,
        "seed": args.seed,
        "v_max": args.v_max,
        "a_max": args.a_max,
        "failed_entries": list(report.failed_entries),
        "failed_checks": list(report.failed_checks),
        "checks": full["checks"],
        "findings": full["findings"],
        "summary": report.summary(),
        "table": table,
        "entries": full["entries"],
        "motion": full["motion"],
        "notes": full["notes"],
        "files": {k: str(v) for k, v in written.items()},
        "report": full,
    }
    _write_json_target(json_out, data)
    if not _emit_json(args, data):
        print(f"reference: {reference_file}, independent coordinates {', '.join(joints)}")
        print(
            f"states: {len(report.sample.q)} within +-{np.round(report.sample.half_width, 6).tolist()} "
            f"of {np.round(report.sample.centre, 6).tolist()}"
        )
        print(table)
    return 0 if report.passed else 1


def _model_to_validate(name: str, params, settings: dict):
    """The model ``name`` of :data:`~ppm_pin.paper.control.study.MODEL_CHOICES`, built for validation."""
    from ..paper.symbolic import derived_model, paper_model
    from ..paper.validation import validate
    from .user_model import _is_model_spec, _load_user_model

    if name not in _validation_model_choices() and _is_model_spec(name):
        return _load_user_model(name)
    if name == "derived":
        return derived_model(params)
    if name == "reference":
        from ..paper.models import ReferenceModel

        return ReferenceModel(params)
    printed = paper_model(params)
    if name == "paper-printed":
        return printed
    log.info("validating the printed model first (eqs. (8)-(14))")
    report = validate(printed, **settings)
    if name == "paper-corrected":
        if report.corrected is None:
            raise UsageError("the harness identified no corrected paper model")
        return report.corrected.model
    from ..paper.models import ConventionAdapted

    return ConventionAdapted(report.model, report.convention, name="paper-printed, convention undone")


def run_validate(args: argparse.Namespace) -> int:
    if args.file is not None:
        if args.reference is not None and args.reference != args.file:
            raise UsageError(f"FILE {args.file} and --reference {args.reference}: give the robot file once")
        args.reference = args.file
    json_out = _json_target(args)
    if args.reference is not None:
        return _validate_against_file(args, json_out)
    _checked_file(args, "--reference")  # refuses --actuated / --floating-base without it
    if args.span is not None:
        raise UsageError("--span: allowed only with --reference FILE")
    folder = None if args.output is None else _OutputFolder(args.output, "--output", args.force)
    from ..errors import ModelEvaluationError
    from ..paper.parameters import Parameters
    from ..paper.reports.validation_report import format_findings, format_table, write_validation_report
    from ..paper.validation import validate
    from ..reports.chain_validation_report import slug

    params = Parameters.paper()
    settings = {
        "n_states": args.n_states,
        "tol": args.tol,
        "seed": args.seed,
        "v_max": args.v_max,
        "a_max": args.a_max,
    }
    model = _model_to_validate(args.model, params, settings)
    name = slug(getattr(model, "name", args.model))
    if folder is not None:
        folder.check([f"validation_{name}{s}" for s in (".md", ".json", "_errors.png", "_accel.png")])
    log.info("validating %s over %d states", args.model, args.n_states)
    try:
        with _progress_bar(f"validating {args.model}", 100, "%", _is_quiet(args)) as bar:
            report = validate(model, **settings, progress=_fraction_callback(bar))
    except ModelEvaluationError as exc:  # e.g. --v-max 1e300: v^2 overflows at the sampled states
        raise ModelEvaluationError(
            f"at the states sampled (--n-states {args.n_states}, --v-max {args.v_max:g} m/s, "
            f"--a-max {args.a_max:g} m/s^2, --seed {args.seed}): {exc}"
        ) from None
    written = {}
    if folder is not None:
        written = folder.write_with(lambda stage: write_validation_report(report, stage))
        for kind, path in written.items():
            log.info("wrote %s: %s", kind, path)
    data = {
        "model": args.model,
        "passed": bool(report.passed),
        "n_states": args.n_states,
        "tol": args.tol,
        "seed": args.seed,
        "v_max_m_s": args.v_max,
        "a_max_m_s2": args.a_max,
        "table": format_table(report),
        "findings": format_findings(report),
        "files": {k: str(v) for k, v in written.items()},
        "report": report.to_dict(),
    }
    _write_json_target(json_out, data)
    if not _emit_json(args, data):
        print(data["table"])
        if data["findings"]:
            print("findings:")
            print(data["findings"])
    return 0 if report.passed else 1
