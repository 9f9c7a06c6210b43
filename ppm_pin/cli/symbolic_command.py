"""``ppm-pin symbolic``: the closed forms of the printed and the derived model, as text or LaTeX,
and the C sources of the derived model (``--emit-c``).
"""

from __future__ import annotations

import argparse

from .arguments import model_name
from .common import _emit_json, _json_target, _write_json_target, log
from .outputs import _OutputFolder

SYMBOLIC_MODELS = ("paper-printed", "derived", "both")
"""What ``ppm-pin symbolic`` prints: the two models with closed forms, or both."""


def add_symbolic(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--model",
        type=model_name(SYMBOLIC_MODELS),
        default="both",
        metavar="MODEL",
        help="paper-printed (eqs. (8)-(14) as printed), derived, or both (default both)",
    )
    p.add_argument("--latex", action="store_true", help="print LaTeX instead of pretty text")
    p.add_argument(
        "--emit-c", metavar="DIR", default=None, help="write the C sources (derived model, eq. (18)) into DIR"
    )


def run_symbolic(args: argparse.Namespace) -> int:
    folder = None if args.emit_c is None else _OutputFolder(args.emit_c, "--emit-c", args.force)
    json_out = _json_target(args)
    if folder is not None:
        from ..paper.symbolic.codegen import HEADER_NAME, SOURCE_NAME

        folder.check([HEADER_NAME, SOURCE_NAME])
    from ..paper.symbolic import render

    names = ("paper-printed", "derived") if args.model == "both" else (args.model,)
    kind_of = {"paper-printed": "paper", "derived": "derived"}  # the names render.py uses
    data: dict = {}
    lines: list[str] = []
    for name in names:
        kind = kind_of[name]
        if args.latex or args.json is not None:
            entries = dict(render.latex_model(kind))
            if kind == "paper":
                entries.update(render.latex_auxiliaries())
            data[name] = {"latex": entries}
            if args.latex:
                lines.append(f"% {name} model")
                lines += [f"{entry} = {latex}" for entry, latex in entries.items()]
                lines.append("")
        if not args.latex:
            lines.append(render.pretty_model(kind))
    written = []
    if folder is not None:
        from ..paper.symbolic.codegen import write_c_sources

        with folder.staging() as stage:
            write_c_sources(stage)
            written = folder.commit(stage)
        for path in written:
            log.info("wrote %s", path)
    data["files"] = [str(p) for p in written]
    _write_json_target(json_out, data)
    if not _emit_json(args, data):
        print("\n".join(lines))
    return 0
