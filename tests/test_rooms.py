"""The rooms of the package import downward only (docs/design.md): a test that fails
when a lower room imports a higher one, or a room imports a peer beside it."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PACKAGE = Path(__file__).parents[1] / "src" / "adaptive_autonomy"

#: Each room's level: a room may import rooms of lower levels only (and itself), never
#: a peer of its own level. The drivers (the node graph, the console, the simulated
#: study) are peers: each builds on the trials room below them.
LEVELS = {
    "core": 0,
    "sim": 1,
    "operators": 1,
    "transport": 1,
    "trials": 2,
    "graph": 3,
    "console": 3,
    "study": 3,
    "cli": 4,
}


def room_of(module: str) -> str:
    """The room of a module path inside the package ("sim.cell" -> "sim"); the
    package's ``python -m`` entry point belongs to the CLI."""
    head = module.split(".")[0]
    if head == "__main__":
        return "cli"
    return head if head in LEVELS else "core"


def imports(path: Path) -> set[str]:
    """Modules of the package that a file imports (also inside functions)."""
    rel = path.relative_to(PACKAGE).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    package = parts if path.name == "__init__.py" else parts[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[: len(package) - (node.level - 1)]
            target = ".".join([*base, *(node.module.split(".") if node.module else [])])
            if target:
                out.add(target)
            else:  # "from . import x" at the package root
                out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
            "adaptive_autonomy."
        ):
            out.add(node.module.split(".", 1)[1])
    return out


def violations() -> list[str]:
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        mine = room_of(".".join(rel.parts))
        for target in sorted(imports(path)):
            theirs = room_of(target)
            if theirs != mine and LEVELS[theirs] >= LEVELS[mine]:
                bad.append(f"{rel}: {mine} imports {target} ({theirs})")
    return bad


def test_rooms_import_downward_only():
    assert violations() == []


def test_the_check_sees_an_upward_import(tmp_path, monkeypatch):
    fake = tmp_path / "adaptive_autonomy"
    (fake / "sim").mkdir(parents=True)
    (fake / "sim" / "cell.py").write_text("def f():\n    from ..transport.record import X\n")
    (fake / "study").mkdir()
    (fake / "study" / "runner.py").write_text("from ..console import app\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    assert violations() == [
        "sim/cell: sim imports transport.record (transport)",
        "study/runner: study imports console (console)",
    ]


def test_every_room_is_in_the_table_and_in_design_md():
    rooms = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()}
    assert rooms == set(LEVELS) - {"core"}
    text = (PACKAGE.parents[1] / "docs" / "design.md").read_text()
    for room in rooms:
        assert f"`{room}/`" in text, room
