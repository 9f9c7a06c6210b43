"""The package's imports point down the data flow, and no module reads another package's private names.

The stage order below is the one place the layering is written as data
(``docs/architecture.md`` explains it): the engine's stages, then the paper's
(``ppm_pin/paper``, one use of the engine), then what sits above both (the CLI,
the benchmarks). A module may import from its own stage or an earlier one; an
import from a later stage fails this test, lazy imports inside functions
included. The paper imports the engine, never the reverse: no module outside
``ppm_pin/paper`` but those above both imports ``ppm_pin.paper`` in any form
(a lazy import, ``importlib.import_module``). A private name (``_x``) may be used only
inside the package that defines it; the root's ``_`` modules (``_arrays``,
``_json``, ``_files``, ``_lazy``) are the shared internals every layer may use.
Within a stage too, data flows one way: no modules import each other in a
circle (lazy imports included).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "ppm_pin"
PAPER = "paper"
"""The paper's package (``ppm_pin.paper``): its subpackages and modules are units of their own."""

ENGINE_STAGES: tuple[tuple[str, ...], ...] = (
    ("_arrays", "_json", "_files", "_lazy", "_cache_dir", "errors"),  # shared internals, the errors
    ("description",),  # robot files (URDF+, MJCF, SDFormat, ...) + loop closures
    ("models",),  # the model interface, the Pinocchio closed chain, mobility, loading
    ("validation",),  # a model against its reference, the gate
    ("control", "studies"),  # eq. (18) for any mechanism, plant, simulation; Monte-Carlo
    ("reports", "viewer"),  # writers, the meshcat view
)
"""The engine: any mechanism, from its file to its reports. It never imports the paper."""

PAPER_STAGES: tuple[tuple[str, ...], ...] = (
    ("paper.parameters", "paper.experiment"),  # Table I, Section V and Tables II, III as data
    ("paper.kinematics", "paper.urdf"),  # eqs. (1)-(2); the robot's URDF+ file
    ("paper.models", "paper.symbolic"),  # its Pinocchio reference, eqs. (8)-(14) printed and derived
    ("paper.validation",),  # the harness and its diagnosis in the paper's terms
    ("paper.control",),  # the rig, the move, the study, findings, Monte-Carlo, identification
    ("paper.reports", "paper.viewer", PAPER),  # its reports, its viewer (and the package)
)
"""The paper: one use of the engine, above every engine stage it uses (its own stages in order)."""

ABOVE_BOTH: tuple[tuple[str, ...], ...] = (
    ("benchmarking",),  # benchmark rows of the engine and of the paper
    ("cli", "__main__"),  # the command line (the paper's robot when FILE is omitted)
)
"""What sits above both products: these, and the facade ``ppm_pin/__init__.py``, may import either."""

STAGES: tuple[tuple[str, ...], ...] = ENGINE_STAGES + PAPER_STAGES + ABOVE_BOTH
"""Stages of the data flow, earliest first; each entry is a top-level module or subpackage of ppm_pin."""

STAGE_OF = {name: i for i, names in enumerate(STAGES) for name in names}
SHARED_PRIVATE = {"_arrays", "_json", "_files", "_lazy", "_cache_dir"}


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def _unit(path: Path) -> str:
    """The top-level module or subpackage of ``ppm_pin`` that ``path`` belongs to.

    Inside ``ppm_pin/paper`` a unit is one level deeper (``paper.models``, ``paper.parameters``):
    the paper has stages of its own."""
    rel = path.relative_to(PACKAGE)
    parts = rel.with_suffix("").parts
    if parts[0] == PAPER and len(parts) > 1:
        return f"{PAPER}.{parts[1]}" if parts[1] != "__init__" else PAPER
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _target_unit(full: list[str]) -> str:
    """The unit of STAGES that the module ``ppm_pin.<full>`` belongs to."""
    if full[0] == PAPER and len(full) > 1:
        return f"{PAPER}.{full[1]}"
    return full[0]


def _package_parts(path: Path) -> list[str]:
    """The package a relative import in ``path`` is relative to (``__init__.py``: its own)."""
    return list(path.parent.relative_to(PACKAGE.parent).parts)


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
            if not parts or parts == [PAPER]:  # from ppm_pin(.paper) import X: X is the unit
                units = [(_target_unit([*parts, n]), [*parts, n]) for n in names]
            else:
                units = [(_target_unit(parts), parts)]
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


ABOVE_BOTH_UNITS = {name for names in ABOVE_BOTH for name in names} | {"__init__"}
"""Units outside the paper that may import it: the CLI, the benchmarks, ``__main__``, the facade."""


def _imports_the_paper(path: Path, tree: ast.AST) -> list[str]:
    """Every way ``path`` reaches ``ppm_pin.paper``: import statements (module level or lazy, absolute or
    relative) and ``importlib.import_module`` / ``__import__`` calls with a literal module name."""
    found = []
    for line, parts, names in _targets(path, tree):
        if parts[:1] == [PAPER] or (not parts and PAPER in names):
            found.append(f"{line}: imports {'.'.join(['ppm_pin', *parts] + ([] if parts else [PAPER]))}")
    base = ".".join(_package_parts(path))
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)):
            continue
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else ""
        target = node.args[0].value
        if name not in ("import_module", "__import__") or not isinstance(target, str):
            continue
        if target.startswith("."):  # relative to the package given (or to this module's)
            anchor = base.split(".")[: len(base.split(".")) - (len(target) - len(target.lstrip(".")) - 1)]
            target = ".".join([*anchor, target.lstrip(".")]).rstrip(".")
        if target == f"ppm_pin.{PAPER}" or target.startswith(f"ppm_pin.{PAPER}."):
            found.append(f"{node.lineno}: {name}({node.args[0].value!r})")
    return found


def _paper_imports() -> list[str]:
    """``file:line: how`` for every module of the engine that imports the paper."""
    out = []
    for path in _modules():
        rel = path.relative_to(PACKAGE.parent)
        unit = _unit(path)
        if unit == PAPER or unit.startswith(f"{PAPER}.") or unit in ABOVE_BOTH_UNITS:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        out += [f"{rel}:{hit} (unit {unit!r} of the engine)" for hit in _imports_the_paper(path, tree)]
    return out


def test_the_engine_never_imports_the_paper():
    """The paper imports the engine, never the reverse (issue 22): outside ``ppm_pin/paper`` only the
    CLI, the benchmarks, ``__main__`` and the facade ``ppm_pin/__init__.py`` may import it."""
    hits = _paper_imports()
    assert not hits, (
        "the engine imports the paper (give the engine a neutral default, and let the paper pass its value):\n"
        + "\n".join(hits)
    )


def test_every_unit_of_the_paper_sits_above_the_engine():
    """Each paper stage comes after every engine stage; the units above both after the paper's."""
    engine = {STAGE_OF[u] for names in ENGINE_STAGES for u in names}
    paper = {STAGE_OF[u] for names in PAPER_STAGES for u in names}
    above = {STAGE_OF[u] for names in ABOVE_BOTH for u in names}
    assert max(engine) < min(paper) and max(paper) < min(above)
    units = {_unit(p) for p in _modules()} - {"__init__"}
    assert {u for u in units if u == PAPER or u.startswith(f"{PAPER}.")} <= {
        u for n in PAPER_STAGES for u in n
    }


@pytest.mark.parametrize(
    "where, source",
    [
        ("models/bad.py", "from ..paper.parameters import Parameters\n"),
        ("models/bad.py", "def f():\n    from ..paper import experiment\n    return experiment\n"),
        ("models/bad.py", "import ppm_pin.paper.kinematics\n"),
        ("control/bad.py", "from ppm_pin.paper.control.rig import PAPER_ENCODER\n"),
        ("models/bad.py", "import importlib\nm = importlib.import_module('ppm_pin.paper.symbolic')\n"),
        ("models/bad.py", "import importlib\nm = importlib.import_module('..paper.urdf', __package__)\n"),
        ("bad.py", "from . import paper\n"),
    ],
    ids=["relative", "lazy", "absolute", "deep", "importlib", "importlib-relative", "the-package"],
)
def test_the_paper_rule_catches_a_violation(tmp_path, monkeypatch, where, source):
    """A module planted in a copy of the layout that imports the paper is reported (the rule can fail);
    the same import from the CLI or from inside the paper is not."""
    fake = tmp_path / "ppm_pin"
    for folder in ("models", "control", "cli", "paper"):
        (fake / folder).mkdir(parents=True)
        (fake / folder / "__init__.py").write_text("")
    (fake / where).write_text(source)
    (fake / "cli" / "ok.py").write_text(source)  # above both: allowed
    (fake / "paper" / "ok.py").write_text("from ..models import bad\n")
    monkeypatch.setattr(__import__(__name__, fromlist=["PACKAGE"]), "PACKAGE", fake)
    hits = _paper_imports()
    assert len(hits) == 1 and hits[0].startswith(f"ppm_pin/{where}:"), hits


@pytest.mark.parametrize(
    "source, message",
    [
        ("from ..control.plant import Plant\n", "imports control.plant"),
        ("from ..paper.symbolic import _forms\n", "private ['_forms']"),
        ("from ..paper.symbolic.numeric import _symbolic_form\n", "private ['_symbolic_form']"),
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


def _module_key(path: Path) -> tuple[str, ...]:
    """The dotted name of ``path`` within ``ppm_pin`` as parts (``()`` for the root ``__init__``)."""
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    return parts[:-1] if parts[-1] == "__init__" else parts


def _import_graph() -> dict[tuple[str, ...], dict[tuple[str, ...], int]]:
    """``{module: {imported module: first line}}`` over the Python modules of ``ppm_pin``.

    ``from .x import y`` imports the submodule ``x.y`` when there is one, else module ``x``;
    ``import ppm_pin.x.y`` imports ``x.y``. Imports of compiled extensions (no ``.py``) and of a
    package's own ``__init__`` (or an ancestor's) from inside that package are left out:
    Python runs a package's ``__init__`` before any of its submodules, so such an import
    only reads the partly initialised package and closes no circle of its own.
    """
    files = {_module_key(p): p for p in _modules()}
    graph: dict[tuple[str, ...], dict[tuple[str, ...], int]] = {}
    for key, path in files.items():
        edges = graph.setdefault(key, {})
        own = {key[:i] for i in range(len(key) + (path.name == "__init__.py"))}  # enclosing packages
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for line, parts, names in _targets(path, tree):
            target = tuple(parts)
            subs = [target + (n,) for n in names if target + (n,) in files]
            if len(subs) < len(names) or not names:
                subs.append(target)  # a name defined in module `target` itself (or `import ppm_pin.x`)
            for sub in subs:
                if sub in files and sub not in own and sub != key:
                    edges[sub] = min(line, edges.get(sub, line))
    return graph


def _strongly_connected(graph) -> list[list]:
    """Tarjan's strongly connected components of ``graph`` with more than one node (iterative)."""
    index: dict = {}
    low: dict = {}
    stack: list = []
    on_stack: set = set()
    components = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    components.append(sorted(component))
    return sorted(components)


def _cycles() -> list[str]:
    """One line per circle of imports: a shortest cycle through the first module of each strongly
    connected component, each step with the file and line of its import, and the whole component."""
    graph = _import_graph()
    file_of = {_module_key(p): p.relative_to(PACKAGE.parent) for p in _modules()}

    def name(key):
        return ".".join(("ppm_pin", *key))

    found = []
    for component in _strongly_connected(graph):
        members = set(component)
        start = component[0]
        previous = {start: None}
        queue, path = [start], None
        while queue and path is None:  # breadth first, inside the component, back to start
            node = queue.pop(0)
            for child in sorted(graph[node]):
                if child == start:
                    path = [node]
                    while previous[path[-1]] is not None:
                        path.append(previous[path[-1]])
                    path = path[::-1] + [start]
                    break
                if child in members and child not in previous:
                    previous[child] = node
                    queue.append(child)
        assert path is not None
        steps = " -> ".join(f"{name(a)} ({file_of[a]}:{graph[a][b]})" for a, b in zip(path, path[1:]))
        found.append(f"{steps} -> {name(start)}; component: {', '.join(name(m) for m in component)}")
    return found


def test_no_modules_import_each_other_in_a_circle():
    """No two modules of ppm_pin import each other, directly or round a longer circle.

    The graph has one node per module file (a package's ``__init__.py`` is the package's node);
    module-level imports and lazy ones inside functions count alike (anything ``ast`` sees as
    an import). Not counted, as :func:`_import_graph` says: a module's import of its own
    package's ``__init__`` (or an ancestor's), so a subpackage ``__init__`` that imports its
    submodules eagerly forms no circle with them; and the lazy facades' ``importlib`` look-ups
    (PEP 562 ``_LAZY``/``_HOME`` dicts), which are not import statements.
    """
    cycles = _cycles()
    assert not cycles, "import circles (break each so data flows one way):\n" + "\n".join(cycles)


@pytest.mark.parametrize(
    "files, expected",
    [
        ({"a.py": "from .b import g\n", "b.py": "from .a import f\n"}, "ppm_pin.models.a"),
        ({"a.py": "def f():\n    from . import b\n", "b.py": "from . import a\n"}, "ppm_pin.models.b"),
        (
            {"a.py": "import ppm_pin.models.b\n", "b.py": "from .c import h\n", "c.py": "from .a import f\n"},
            "ppm_pin.models.c",
        ),
        ({"__init__.py": "from .a import f\n", "a.py": "from . import names_in_init\n"}, None),
        ({"a.py": "from . import b\n", "b.py": "from .. import errors\n"}, None),
    ],
    ids=["mutual", "lazy", "three", "own-init", "one-way"],
)
def test_the_circle_check_catches_a_circle(tmp_path, monkeypatch, files, expected):
    """Modules planted in a copy of the layout: a circle is reported (the check above can fail);
    an eager ``__init__`` importing its submodules, and a one-way chain, are not."""
    fake = tmp_path / "ppm_pin"
    (fake / "models").mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "errors.py").write_text("")
    (fake / "models" / "__init__.py").write_text("")
    for name, source in files.items():
        (fake / "models" / name).write_text(source)
    monkeypatch.setattr(__import__(__name__, fromlist=["PACKAGE"]), "PACKAGE", fake)
    cycles = _cycles()
    if expected is None:
        assert not cycles, cycles
    else:
        assert len(cycles) == 1 and expected in cycles[0], cycles


# ------------------------------------------------------------------------------------------ the CLI


def _registered_commands():
    from ppm_pin.cli.commands import COMMANDS

    return COMMANDS


def _imported_modules(path: Path) -> set[str]:
    """Dotted names of the ppm_pin modules ``path`` imports (``from .x import y``: ``x`` and ``x.y``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()
    for _, parts, names in _targets(path, tree):
        found.add(".".join(("ppm_pin", *parts)))
        found |= {".".join(("ppm_pin", *parts, n)) for n in names}
    return found


@pytest.mark.parametrize("command", _registered_commands(), ids=lambda c: c.name)
def test_every_command_has_its_own_module(command):
    """A command's parser setup and run function (found from the registry) are defined in its own
    module, ``ppm_pin/cli/<name>_command.py``, which holds no other command's and imports no other
    command's module: what two commands share lives in a shared module of ``ppm_pin.cli``."""
    add, run = command.add_arguments, command.run
    home = f"ppm_pin.cli.{command.name}_command"
    assert (add.__module__, run.__module__) == (home, home), (command.name, add, run)
    others = [c for c in _registered_commands() if c is not command]
    sharing = [c.name for c in others if home in (c.add_arguments.__module__, c.run.__module__)]
    assert not sharing, f"{home} also holds the command(s) {sharing}"
    imported = _imported_modules(PACKAGE / "cli" / f"{command.name}_command.py")
    theirs = imported & {f"ppm_pin.cli.{c.name}_command" for c in others}
    assert not theirs, (
        f"{home} imports another command's module {sorted(theirs)}; share through a shared module"
    )


def test_every_command_module_is_a_registered_command():
    """No ``ppm_pin/cli/*_command.py`` is left over from a command that is not registered."""
    registered = {f"{c.name}_command.py" for c in _registered_commands()}
    files = {p.name for p in (PACKAGE / "cli").glob("*_command.py")}
    assert files == registered, (sorted(files - registered), sorted(registered - files))
