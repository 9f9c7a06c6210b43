"""The README and the docs pages: quickstart, CI command, runnable examples, links.

The README quickstart holds exactly two commands, and CI runs the test one
verbatim. The README's library example and every Python block of a docs page
preceded by the marker line ``<!-- executed by tests/test_readme.py -->`` are
run, each in a fresh namespace and a temporary working directory, so an
example that drifts from the API fails here.
"""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README_MAX_LINES = 250
RUN_MARKER = "<!-- executed by tests/test_readme.py -->"
_MARKED_BLOCK = re.compile(re.escape(RUN_MARKER) + r"\n```python\n(.*?)```", flags=re.S)
_LINK = re.compile(r"\]\(([^)\s]+)\)")


def _quickstart_commands():
    text = (ROOT / "README.md").read_text()
    section = text.split("## Quickstart", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```bash\n(.*?)```", section, flags=re.S)
    return [line for b in blocks for line in b.splitlines() if line.strip() and not line.startswith("#")]


def _marked_blocks():
    found = []
    for page in sorted(DOCS.rglob("*.md")):
        text = page.read_text()
        blocks = _MARKED_BLOCK.findall(text)
        assert len(blocks) == text.count(RUN_MARKER), (
            f"{page}: a run marker not followed by a ```python block"
        )
        found += [pytest.param(code, id=f"{page.relative_to(ROOT)}[{i}]") for i, code in enumerate(blocks)]
    return found


def test_quickstart_has_two_commands():
    commands = _quickstart_commands()
    assert len(commands) == 2, commands
    assert "pip install" in commands[0] and "ppm-pin" in commands[0]
    assert "pytest" in commands[1]


def test_ci_runs_the_readme_test_command_in_a_fresh_venv():
    ci = (ROOT / ".ci" / "run").read_text()
    assert "rm -rf .venv" in ci
    assert _quickstart_commands()[1] in ci.splitlines()


def test_readme_is_short():
    n_lines = len((ROOT / "README.md").read_text().splitlines())
    assert n_lines <= README_MAX_LINES, f"README.md has {n_lines} lines; keep it <= {README_MAX_LINES}"


def test_readme_links_point_to_files_of_the_repository():
    text = (ROOT / "README.md").read_text()
    local = [t for t in _LINK.findall(text) if "://" not in t and not t.startswith("#")]
    assert local, "the README links no page of docs/"
    missing = [t for t in local if not (ROOT / t.split("#", 1)[0]).exists()]
    assert not missing, f"README.md links files that do not exist: {missing}"


def test_library_example_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    section = text.split("## Library use", 1)[1].split("\n## ", 1)[0]
    (code,) = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md: Library use", "exec"), {})


def test_some_docs_blocks_are_marked_to_run():
    assert len(_marked_blocks()) >= 3


@pytest.mark.parametrize("code", _marked_blocks())
def test_docs_example_runs(code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs example", "exec"), {})


def test_the_docs_have_the_tutorial_and_the_notebook_pages_in_their_navigation():
    """The bring-your-own-model tutorial and the notebook page (remote kernel, SSH tunnel) are in the site."""
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    assert "byom.md" in nav and "notebooks.md" in nav
    notebooks = (ROOT / "docs" / "notebooks.md").read_text(encoding="utf-8")
    assert "jupyter_cell" in notebooks and "ssh -L" in notebooks
    byom = (ROOT / "docs" / "byom.md").read_text(encoding="utf-8")
    assert "validate(" in byom and "TermSet" in byom
