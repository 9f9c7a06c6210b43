"""The package's imports point down the data flow, and no module reads another package's private names.

The stage order below is the one place the layering is written as data
(``docs/architecture.md`` explains it). A module may import from its own
stage or an earlier one; an import from a later stage fails this test, lazy
imports inside functions included. A private name (``_x``) may be used only
inside the package that defines it; the root's ``_`` modules (``_arrays``,
``_json``, ``_files``, ``_lazy``) are the shared internals every layer may use.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "ppm_pin"

STAGES: tuple[tuple[str, ...], ...] = (
    (
        "_arrays",
        "_json",
        "_files",
        "_lazy",
        "_cache_dir",
        "errors",
    ),  # shared internals and the error hierarchy
    ("parameters", "experiment"),  # Table I, the experiment of Section V and Tables II, III
    ("kinematics", "description"),  # eq. (1)-(2); URDF + loop closures
    ("models", "symbolic"),  # Pinocchio reference and other models; closed forms
    ("validation",),  # models against the reference, the gate
    ("control",),  # controller, plant, simulation, studies
    ("reports", "viewer", "benchmarking"),  # writers, the meshcat view, benchmarks
    ("cli", "__main__"),  # the command line (and `python -m ppm_pin`)
)
"""Stages of the data flow, earliest first; each entry is a top-level module or subpackage of ppm_pin."""

STAGE_OF = {name: i for i, names in enumerate(STAGES) for name in names}
SHARED_PRIVATE = {"_arrays", "_json", "_files", "_lazy", "_cache_dir"}


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def _unit(path: Path) -> str:
    """The top-level module or subpackage of ``ppm_pin`` that ``path`` belongs to."""
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _package_parts(path: Path) -> list[str]:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    return parts if path.name == "__init__.py" else parts[:-1]


def _targets(path: Path, tree: ast.AST):
    """``(line, absolute module parts within ppm_pin, imported names)`` of every ppm_pin import."""
    base = _package_parts(path)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "ppm_pin":
                    yield node.lineno, parts[1:], []
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = base[: len(base) - (node.level - 1)]
                parts = anchor + (node.module.split(".") if node.module else [])
            else:
                parts = (node.module or "").split(".")
            if parts and parts[0] == "ppm_pin":
                yield node.lineno, parts[1:], [a.name for a in node.names]


def _third_party_aliases(tree: ast.AST) -> set[str]:
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {
                (a.asname or a.name).split(".")[0] for a in node.names if not a.name.startswith("ppm_pin")
            }
        elif (
            isinstance(node, ast.ImportFrom)
            and not node.level
            and not (node.module or "").startswith("ppm_pin")
        ):
            names |= {a.asname or a.name for a in node.names}
    return names


def _violations() -> tuple[list[str], list[str]]:
    later, private = [], []
    for path in _modules():
        rel = path.relative_to(PACKAGE.parent)
        if path.parent == PACKAGE and path.name == "__init__.py":
            continue  # the package facade re-exports the main names of several stages
        unit = _unit(path)
        assert unit in STAGE_OF, f"{rel}: '{unit}' has no stage in STAGES; add it where it belongs"
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for line, parts, names in _targets(path, tree):
            if not parts:  # from ppm_pin import X / from .. import X: X is the unit
                units = [(n, [n]) for n in names]
            else:
                units = [(parts[0], parts)]
            for target, full in units:
                if target not in STAGE_OF:
                    continue
                if STAGE_OF[target] > STAGE_OF[unit]:
                    later.append(
                        f"{rel}:{line}: {unit} (stage {STAGE_OF[unit]}) imports {'.'.join(full)} "
                        f"(stage {STAGE_OF[target]})"
                    )
                if target == unit or target in SHARED_PRIVATE:
                    continue
                dotted = full[1:] + ([n for n in names] if parts else [])
                bad = [p for p in dotted if p.startswith("_") and not p.startswith("__")]
                if bad:
                    private.append(f"{rel}:{line}: {unit} reads {target}'s private {bad}")
        allowed = _third_party_aliases(tree) | {"self", "cls"}
        for node in ast.walk(tree):
            if not (
                isinstance(node, ast.Attribute)
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
            ):
                continue
            v = node.value
            if isinstance(v, ast.Name) and v.id in allowed:
                continue
            if isinstance(v, ast.Call) and isinstance(v.func, ast.Name) and v.func.id == "super":
                continue
            private.append(f"{rel}:{node.lineno}: reads private attribute {ast.unparse(node)}")
    return later, private


def test_every_unit_has_a_stage():
    units = {_unit(p) for p in _modules()} - {"__init__"}
    assert units <= set(STAGE_OF), sorted(units - set(STAGE_OF))


def test_imports_only_point_down_the_data_flow():
    later, _ = _violations()
    assert not later, "imports from a later stage:\n" + "\n".join(later)


def test_no_module_reads_another_packages_private_names():
    _, private = _violations()
    assert not private, "\n".join(private)


@pytest.mark.parametrize(
    "source, message",
    [
        ("from ..control.plant import Plant\n", "imports control.plant"),
        ("from ..symbolic import _forms\n", "private ['_forms']"),
        ("from ..symbolic.numeric import _symbolic_form\n", "private ['_symbolic_form']"),
        ("def f(m):\n    return m._k\n", "private attribute m._k"),
    ],
)
def test_the_checks_catch_a_violation(tmp_path, monkeypatch, source, message):
    """A module planted in a copy of the layout is reported (the checks above can fail)."""
    fake = tmp_path / "ppm_pin"
    (fake / "models").mkdir(parents=True)
    (fake / "models" / "__init__.py").write_text("")
    (fake / "models" / "bad.py").write_text(source)
    monkeypatch.setattr(__import__(__name__, fromlist=["PACKAGE"]), "PACKAGE", fake)
    later, private = _violations()
    assert any(message in v for v in later + private), (later, private)
