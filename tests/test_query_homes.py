"""One home for queries: only ``labeltool/store/`` and one ``service.py`` per package touch the database.

Everything else calls plain functions of those modules with a session. This test reads the
source of every other module of ``labeltool/`` (the AST, not the text) and fails, naming the
file and line, when it builds SQL (``select(``, ``update(``, ``text(``, ``func``... from
``sqlalchemy``), runs it (``.execute(``, ``.scalars(``, ``.scalar(``, ``.add_all(``,
``.flush(``; ``session.add/get/delete/refresh(``), or imports an ORM model class from
``labeltool.store.models`` outside ``if TYPE_CHECKING:`` (type hints are fine).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "labeltool"
QUERY_BUILDERS = frozenset({
    "select", "insert", "update", "delete", "text", "func", "and_", "or_", "not_", "exists", "case", "literal",
    "literal_column", "union", "union_all", "join", "outerjoin", "bindparam", "column", "table", "tuple_",
    "distinct", "desc", "asc", "cast", "null", "true", "false", "joinedload", "selectinload", "aliased",
})
RUNS_SQL = frozenset({"execute", "scalars", "scalar", "add_all", "flush", "exec_driver_sql"})
SESSION_METHODS = frozenset({"add", "get", "delete", "refresh", "merge", "expunge"})
SESSION_NAMES = frozenset({"session", "s", "sess"})
MODEL_CONSTANTS = frozenset({"ROLES", "SKILL_LEVELS", "SPLITS", "utcnow"})  # plain values, not tables


def allowed(path: Path) -> bool:
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] == "store" or path.name == "service.py"


def _type_checking_lines(tree: ast.AST) -> set[int]:
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                lines.update(range(child.lineno, (child.end_lineno or child.lineno) + 1))
    return lines


def offences(source: str) -> list[tuple[int, str, str]]:
    """``(line, kind, detail)`` for every way ``source`` touches the database itself."""
    tree = ast.parse(source)
    typing_only = _type_checking_lines(tree)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names = {a.name for a in node.names}
            if node.module.split(".")[0] == "sqlalchemy" and names & QUERY_BUILDERS:
                out.append((node.lineno, "builds SQL", f"from {node.module} import {', '.join(sorted(names & QUERY_BUILDERS))}"))
            if node.module == "labeltool.store.models" and names - MODEL_CONSTANTS and node.lineno not in typing_only:
                out.append((node.lineno, "imports ORM models", ", ".join(sorted(names - MODEL_CONSTANTS))))
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            attr, owner = node.func.attr, node.func.value
            if attr in RUNS_SQL:
                out.append((node.lineno, "runs SQL", f".{attr}("))
            elif attr in SESSION_METHODS and isinstance(owner, ast.Name) and owner.id in SESSION_NAMES:
                out.append((node.lineno, "uses the session", f"{owner.id}.{attr}("))
    return sorted(out)


def modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if not allowed(p))


@pytest.mark.parametrize(
    "source, expected",
    [
        # a query built and run outside the store
        ("from sqlalchemy import select\nrows = session.execute(select(X))", ["builds SQL", "runs SQL"]),
        # an ORM object fetched and written through the session
        ("row = session.get(Label, 3)\ns.add(row)", ["uses the session", "uses the session"]),
        # an ORM class imported for use (constructing rows)
        ("from labeltool.store.models import Run, utcnow", ["imports ORM models"]),
        # type hints only, constants, dict.get and set.add are fine
        ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from labeltool.store.models import Frame\n"
         "from labeltool.store.models import SPLITS\nd.get('k')\nseen.add(1)", []),
    ],
)
def test_the_checker_sees_queries(source, expected):
    assert [kind for _, kind, _ in offences(source)] == expected


def test_only_the_store_and_service_modules_touch_the_database():
    found = {
        str(path.relative_to(PACKAGE.parent)): offences(path.read_text(encoding="utf-8"))
        for path in modules()
    }
    found = {k: v for k, v in found.items() if v}
    lines = [f"{path}:{line}: {kind}: {detail}" for path, items in found.items() for line, kind, detail in items]
    assert not lines, (
        "database access outside labeltool/store/ and the packages' service.py (move the query into "
        "store/ or the package's service.py and call it with the session):\n" + "\n".join(lines)
    )
    assert len(modules()) > 60  # the scan sees the whole package
