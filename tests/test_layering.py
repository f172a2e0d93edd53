"""The floors of the code base, bottom up: ``radarlab`` core (everything under ``radarlab/``
but ``radarlab/commands/`` and ``radarlab/cli.py``) <- ``ingest`` <- ``analyses`` <- the
commands. A module may import its own floor and the floors below it, never one above; this
test reads every import statement (also those inside functions) and names each that breaks
the rule."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FLOOR = {"radarlab": 0, "ingest": 1, "analyses": 2, "commands": 3}


def _floor_of_module(path: Path, root: Path) -> int:
    rel = path.relative_to(root).parts
    if rel[0] == "radarlab":
        return FLOOR["commands"] if rel[1] in ("commands", "cli.py") else FLOOR["radarlab"]
    return FLOOR[rel[0]]


def _floor_of_import(name: str) -> int | None:
    parts = name.split(".")
    if parts[0] == "radarlab":
        return FLOOR["commands"] if len(parts) > 1 and parts[1] in ("commands", "cli") else FLOOR["radarlab"]
    return FLOOR.get(parts[0]) if parts[0] in ("ingest", "analyses") else None


def _imports(tree: ast.AST) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
    return out


def violations(root: Path = ROOT) -> list[str]:
    """Every import of a higher floor, as ``path:line: imports name``."""
    bad = []
    for package in ("radarlab", "ingest", "analyses"):
        for path in sorted((root / package).rglob("*.py")):
            own = _floor_of_module(path, root)
            for line, name in _imports(ast.parse(path.read_text(encoding="utf-8"), str(path))):
                floor = _floor_of_import(name)
                if floor is not None and floor > own:
                    bad.append(f"{path.relative_to(root)}:{line}: imports {name}")
    return bad


def test_no_module_imports_a_higher_floor():
    bad = violations()
    assert not bad, "layering broken:\n" + "\n".join(bad)


@pytest.mark.parametrize(
    "module, source, broken",
    [
        ("radarlab/sim/x.py", "from ingest.manifest import load_session\n", True),
        ("radarlab/viz/x.py", "def f():\n    import analyses.report\n", True),
        ("ingest/x.py", "from analyses.steps import per_step\n", True),
        ("ingest/x.py", "from radarlab.commands.common import emit_json\n", True),
        ("analyses/x.py", "from ingest.manifest import load_session\n", False),
        ("radarlab/commands/x.py", "from analyses.comparison import run_comparison\n", False),
        ("radarlab/sim/x.py", "from radarlab.session import Session\n", False),
    ],
)
def test_the_layering_check_can_fail(tmp_path, module, source, broken):
    for package in ("radarlab", "ingest", "analyses"):
        (tmp_path / package).mkdir()
    path = tmp_path / module
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(source)
    assert bool(violations(tmp_path)) is broken
