"""The public surface is what users call: every name in an ``__all__`` exists, is documented where
the API pages render it, and is used somewhere outside its module.

"Used" means the name appears as a word in another file of the project: the package, the tests,
the docs, the benchmarks, the scripts or the README, outside the package that defines it (``ppm_pin/<name>``,
or a subpackage of ``ppm_pin/paper``, as ``tests/test_architecture.py`` counts packages). A name only its
own package uses belongs in no ``__all__``: it is ``_private`` to the package (``docs/architecture.md``),
unless an ``__init__`` re-exports it. Two kinds of names stay
public without an outside user, because a user holds them anyway: the type a public function
returns or takes, or one of its defaults (a dataclass field's too): the API page shows them in the
signature. The command modules' ``add_<name>``/``run_<name>`` are found by the registry by name
and carry no ``__all__``.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "ppm_pin"
USER_FILES = (
    "ppm_pin/**/*.py",
    "tests/**/*.py",
    "docs/**/*.md",
    "benchmarks/*.py",
    "scripts/*.py",
    "README.md",
)
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _dotted(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _all_of(tree: ast.Module) -> list[str] | None:
    for node in tree.body:
        targets = (
            node.targets
            if isinstance(node, ast.Assign)
            else [node.target]
            if isinstance(node, ast.AnnAssign)
            else []
        )
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
            return list(ast.literal_eval(node.value))
    return None


def _public_modules() -> dict[Path, tuple[ast.Module, list[str]]]:
    """Every module of the package with an ``__all__`` whose path has no ``_``-prefixed part."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).parts
        if any(p.startswith("_") and p != "__init__.py" for p in parts):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        names = _all_of(tree)
        if names is not None:
            out[path] = (tree, names)
    return out


MODULES = _public_modules()


def _words_by_file() -> dict[Path, set[str]]:
    found: dict[Path, set[str]] = {}
    for pattern in USER_FILES:
        for path in ROOT.glob(pattern):
            if path.is_file() and "site" not in path.relative_to(ROOT).parts[:1]:
                found[path] = set(_WORD.findall(path.read_text(encoding="utf-8", errors="replace")))
    return found


def _held_by_public_signatures(tree: ast.Module, public: set[str]) -> set[str]:
    """Names in the annotations and defaults of the module's public functions and classes."""
    held: set[str] = set()

    def names_in(node) -> set[str]:
        out = set()
        for n in ast.walk(node):
            if isinstance(n, ast.Name):
                out.add(n.id)
            elif isinstance(n, ast.Constant) and isinstance(n.value, str):  # a string annotation
                out |= set(_WORD.findall(n.value))
        return out

    for node in tree.body:
        if not isinstance(node, (ast.FunctionDef, ast.ClassDef)) or node.name not in public:
            continue
        for sub in ast.walk(node):
            if isinstance(sub, ast.FunctionDef) and (
                sub is node or not sub.name.startswith("_") or sub.name == "__init__"
            ):
                a = sub.args
                for part in [*a.defaults, *(d for d in a.kw_defaults if d is not None), sub.returns]:
                    if part is not None:
                        held |= names_in(part)
                for arg in [*a.posonlyargs, *a.args, *a.kwonlyargs]:
                    if arg.annotation is not None:
                        held |= names_in(arg.annotation)
            elif isinstance(sub, ast.AnnAssign) and isinstance(node, ast.ClassDef):
                held |= names_in(sub.annotation) | (names_in(sub.value) if sub.value is not None else set())
    return held


@pytest.mark.parametrize("path", list(MODULES), ids=lambda p: _dotted(p))
def test_every_name_in_all_exists_and_is_public(path):
    module = importlib.import_module(_dotted(path))
    _, names = MODULES[path]
    assert len(names) == len(set(names)), f"{_dotted(path)}.__all__ names a name twice"
    assert not [n for n in names if n.startswith("_")], f"{_dotted(path)}.__all__ holds private names"
    missing = [n for n in names if not hasattr(module, n)]
    assert not missing, f"{_dotted(path)}.__all__ names what the module does not define: {missing}"


def _package_of(path: Path) -> tuple[str, ...]:
    """The package a file belongs to, as ``tests/test_architecture.py`` counts them: ``ppm_pin/<name>``,
    or one of the paper's subpackages (``ppm_pin/paper/<name>``); a root module is its own."""
    parts = path.relative_to(PACKAGE).parts
    if parts[0] == "paper" and len(parts) > 2:
        return parts[:2]
    return parts[:1]


def test_every_name_in_all_has_a_user_outside_its_package():
    """A submodule's ``__all__`` holds what users of its package call: a name used only by its own
    package's modules is ``_private`` to the package (its siblings import it as such), unless the
    package re-exports it (a word of any ``__init__``) or a public signature holds it."""
    words = _words_by_file()
    exported = set().union(*(w for p, w in words.items() if p.name == "__init__.py"))
    unused = []
    for path, (tree, names) in MODULES.items():
        if path.name == "__init__.py":
            continue
        package = _package_of(path)
        others = set().union(
            *(w for p, w in words.items() if not (p.is_relative_to(PACKAGE) and _package_of(p) == package))
        )
        held = _held_by_public_signatures(tree, set(names))
        unused += [
            f"{_dotted(path)}.{n}" for n in names if n not in others and n not in held and n not in exported
        ]
    assert not unused, (
        "names in an __all__ that nothing outside their package uses (make them _private to it, or use "
        "them): " + ", ".join(unused)
    )


@pytest.mark.parametrize("path", [p for p in MODULES if p.name == "__init__.py"], ids=lambda p: _dotted(p))
def test_every_class_and_function_a_package_exports_is_documented(path):
    module = importlib.import_module(_dotted(path))
    _, names = MODULES[path]
    bare = [
        n
        for n in names
        if (inspect.isclass(getattr(module, n)) or inspect.isfunction(getattr(module, n)))
        and not (inspect.getdoc(getattr(module, n)) or "").strip()
    ]
    assert not bare, f"{_dotted(path)} exports without a docstring: {bare}"
