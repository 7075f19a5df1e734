"""The goals of docs/performance.md at a glance: every row of the benchmarks' blocks that
is held to a goal, gathered into one table between ``<!-- goals:start -->`` and
``<!-- goals:end -->`` at the head of the page. Each benchmark refreshes it when it writes
its block (``bench_inference.write_block``); a test checks that it is the rendering of the
blocks below it, so it cannot go stale.

    .venv/bin/python benchmarks/perf_goals.py          # rewrite the table from the blocks
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "performance.md"
START, END = "<!-- goals:start -->", "<!-- goals:end -->"
_BLOCK = re.compile(r"<!-- (\w+):start -->\n(.*?)\n<!-- \1:end -->", re.S)


def goal_rows(text: str) -> list[tuple[str, str, str, str, str, str]]:
    """(benchmark, its date, figure, measured, goal, verdict) for each row of a block that
    has a goal, in the page's order."""
    out = []
    for name, body in _BLOCK.findall(text):
        if name == "goals":
            continue
        lines = body.splitlines()
        date = lines[0].split(":", 1)[0] if lines else ""
        for line in lines:
            if not line.startswith("| ") or line.startswith(("| figure |", "| --- |")):
                continue
            cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
            if len(cells) == 4 and cells[2]:
                out.append((name, date, *cells))
    return out


def goals_table(text: str) -> str:
    """The table of every goal of the page, its verdict as the benchmark wrote it (**bold**
    when not met), and how many are met."""
    rows = goal_rows(text)
    lines = [
        "| benchmark (run of) | figure | measured | goal | |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name, date, figure, measured, goal, verdict in rows:
        mark = verdict if verdict == "met" else f"**{verdict}**"
        lines.append(f"| `{name}` ({date}) | {figure} | {measured} | {goal} | {mark} |")
    met = sum(r[5] == "met" for r in rows)
    lines.append(f"| | **{met} of {len(rows)} met** | | | |")
    return "\n".join(lines)


def refresh(text: str) -> str:
    """``text`` with its goals table rewritten from its blocks (the markers must exist)."""
    if START not in text or END not in text:
        raise SystemExit(f"docs/performance.md has no {START} ... {END} markers")
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{START}\n{goals_table(text)}\n{END}{tail}"


def main() -> int:
    DOC.write_text(refresh(DOC.read_text()))
    print(f"rewrote the goals table of {DOC}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
