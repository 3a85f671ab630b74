"""Functions stay small (issue 8): none in the model, the mobility package,
the simulate and mobility commands or the simulation figures is over 100
lines without its docstring, except those named here with the reason."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FILES = (
    sorted((ROOT / "model").glob("*.py"))
    + sorted((ROOT / "slapsig" / "mobility").glob("*.py"))
    + [ROOT / "slapsig" / "commands" / n for n in ("simulate.py", "mobility.py")]
    + [ROOT / "slapsig" / "report" / "simulation_figures.py"]
)
LIMIT = 100
#: Kept whole on purpose, with the reason (the function's comment says it in full).
EXEMPT = {
    ("model/reynolds.py", "_jfo_psor"): "numba kernel of the transient model's hot loop",
}


def _body_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    n = node.end_lineno - node.lineno + 1
    first = node.body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
        n -= first.end_lineno - first.lineno + 1
    return n


def _long_functions(path: Path) -> list[tuple[str, int]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return [
        (node.name, _body_lines(node))
        for node in ast.walk(tree)
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and _body_lines(node) > LIMIT
    ]


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_function_over_100_lines(path):
    rel = str(path.relative_to(ROOT))
    long = [(name, n) for name, n in _long_functions(path) if (rel, name) not in EXEMPT]
    assert not long, f"{rel}: split along their steps: {long}"


def test_the_counter_counts_without_the_docstring(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(LIMIT - 1))  # with the def line: LIMIT lines
    f = tmp_path / "m.py"
    f.write_text(f'def ok():\n    """doc\n\n    more doc\n    """\n{body}\n\ndef too_long():\n    y = 0\n{body}\n')
    assert _long_functions(f) == [("too_long", LIMIT + 1)]
