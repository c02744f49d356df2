"""Functions short enough to read at once: over LIMIT lines (docstring not counted), a function says why.

The reason is a docstring paragraph starting with "Length:". ``python tests/test_function_length.py``
lists every function over LIMIT lines in crackvision/ and sim/ (with or without a reason).
The test holds the modules whose rooms were split for it (the image pipeline, the Mosaic
type and its construction); the rest of the tree is listed, not yet held.
"""

from __future__ import annotations

import ast
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).parent.parent
LIMIT = 80
HELD = ["crackvision/image", "crackvision/mosaic.py", "crackvision/planar.py"]


def long_functions(paths, limit: int = LIMIT) -> list[tuple[str, str, int, bool]]:
    """(file, qualified name, lines, has a reason) of every function longer than `limit` lines.

    A function's lines run from its ``def`` to its last statement, without its docstring
    (documentation is not what makes a function hard to read at once).
    """
    out = []
    files = sorted(f for p in paths for f in ([p] if p.is_file() else p.rglob("*.py")))
    for f in files:
        tree = ast.parse(f.read_text(), filename=str(f))
        stack = [(tree, "")]
        while stack:
            node, prefix = stack.pop()
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    name = prefix + child.name
                    if not isinstance(child, ast.ClassDef):
                        n = child.end_lineno - child.lineno + 1
                        first = child.body[0]
                        if ast.get_docstring(child) is not None:
                            n -= first.end_lineno - first.lineno + 1
                        if n > limit:
                            doc = ast.get_docstring(child) or ""
                            reason = any(p.lstrip().startswith("Length:") for p in doc.split("\n\n"))
                            out.append((str(f.relative_to(ROOT)), name, n, reason))
                    stack.append((child, name + "."))
    return sorted(out)


def test_counts_lines_from_def_to_last_statement(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(LIMIT))   # def + LIMIT lines: one over
    short = "\n".join(f"    x{i} = {i}" for i in range(LIMIT - 1))
    reason = '    """Long.\n\n    Length: one table of constants.\n    """\n' + body
    (tmp_path / "m.py").write_text(f"def long():\n{body}\n\n\ndef ok():\n{short}\n\n\nclass C:\n"
                                   + textwrap.indent(f"def why():\n{reason}\n", "    "))
    global ROOT
    root, ROOT = ROOT, tmp_path
    try:
        found = long_functions([tmp_path])
    finally:
        ROOT = root
    assert found == [("m.py", "C.why", LIMIT + 1, True), ("m.py", "long", LIMIT + 1, False)]


def test_held_modules_have_no_long_function_without_a_reason():
    bare = [(f, name, n) for f, name, n, reason in long_functions([ROOT / p for p in HELD]) if not reason]
    assert not bare, f"functions over {LIMIT} lines without a 'Length:' reason in the docstring: {bare}"


if __name__ == "__main__":
    rows = long_functions([ROOT / "crackvision", ROOT / "sim"])
    for f, name, n, reason in rows:
        print(f"{n:4d}  {f}:{name}{'  (reason given)' if reason else ''}")
    print(f"{len(rows)} functions over {LIMIT} lines, {sum(not r for *_, r in rows)} without a reason",
          file=sys.stderr)
