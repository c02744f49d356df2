"""The shape of the code: functions short enough to read at once, no private name across modules.

A function over LIMIT lines (its docstring not counted) says why in a docstring paragraph
starting with "Length:". A name starting with an underscore is used only in the module
that defines it. ``python tests/test_code_shape.py`` lists both kinds of finding for all of
crackvision/ and sim/; the tests hold the whole tree to both rules (HELD_LENGTH, HELD_PRIVATE).
"""

from __future__ import annotations

import ast
import textwrap
from pathlib import Path

ROOT = Path(__file__).parent.parent
LIMIT = 80
# the modules each rule holds
HELD_LENGTH = ["crackvision", "sim"]  # the whole tree
HELD_PRIVATE = ["crackvision", "sim"]  # the whole tree


def long_functions(paths, limit: int = LIMIT) -> list[tuple[str, str, int, bool]]:
    """(file, qualified name, lines, has a reason) of every function longer than `limit` lines.

    A function's lines run from its ``def`` to its last statement, without its docstring
    (documentation is not what makes a function hard to read at once).
    """
    out = []
    for f in _files(paths):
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


def _files(paths):
    return sorted(f for p in paths for f in ([p] if p.is_file() else p.rglob("*.py")))


def private_uses(paths) -> list[tuple[str, int, str]]:
    """(file, line, use) of every private name taken from another module.

    ``from x import _y`` always counts; ``obj._y`` counts unless `obj` is ``self`` or
    ``cls`` or the file itself defines ``_y`` (a class reading its own private
    attribute of another instance).
    """
    out = []
    for f in _files(paths):
        tree = ast.parse(f.read_text(), filename=str(f))
        own = {n.name for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
        own |= {t.attr for n in ast.walk(tree) if isinstance(n, (ast.Assign, ast.AnnAssign))
                for t in (n.targets if isinstance(n, ast.Assign) else [n.target]) if isinstance(t, ast.Attribute)}
        own |= {t.id for n in ast.walk(tree) if isinstance(n, ast.Assign) for t in n.targets if isinstance(t, ast.Name)}
        for n in ast.walk(tree):
            if isinstance(n, ast.ImportFrom):
                out += [(str(f.relative_to(ROOT)), n.lineno, f"from {'.' * n.level}{n.module} import {a.name}")
                        for a in n.names if a.name.startswith("_") and not a.name.startswith("__")]
            elif (isinstance(n, ast.Attribute) and n.attr.startswith("_") and not n.attr.startswith("__")
                  and isinstance(n.value, ast.Name) and n.value.id not in ("self", "cls") and n.attr not in own):
                out.append((str(f.relative_to(ROOT)), n.lineno, f"{n.value.id}.{n.attr}"))
    return sorted(out)


def test_private_uses_are_found(tmp_path, monkeypatch):
    (tmp_path / "a.py").write_text("from .b import _hidden, shown\nimport b\nx = b._inner\n"
                                   "class C:\n    def __init__(self):\n        self._v = 1\n"
                                   "    def same(self, other):\n        return other._v\n")
    monkeypatch.setitem(globals(), "ROOT", tmp_path)   # file names relative to the fixture's folder
    found = private_uses([tmp_path])
    assert found == [("a.py", 1, "from .b import _hidden"), ("a.py", 3, "b._inner")]


def test_held_modules_use_no_private_name_of_another_module():
    assert private_uses([ROOT / p for p in HELD_PRIVATE]) == []


def test_counts_lines_from_def_to_last_statement(tmp_path, monkeypatch):
    body = "\n".join(f"    x{i} = {i}" for i in range(LIMIT))   # def + LIMIT lines: one over
    short = "\n".join(f"    x{i} = {i}" for i in range(LIMIT - 1))
    reason = '    """Long.\n\n    Length: one table of constants.\n    """\n' + body
    (tmp_path / "m.py").write_text(f"def long():\n{body}\n\n\ndef ok():\n{short}\n\n\nclass C:\n"
                                   + textwrap.indent(f"def why():\n{reason}\n", "    "))
    monkeypatch.setitem(globals(), "ROOT", tmp_path)
    found = long_functions([tmp_path])
    assert found == [("m.py", "C.why", LIMIT + 1, True), ("m.py", "long", LIMIT + 1, False)]


def test_held_modules_have_no_long_function_without_a_reason():
    bare = [(f, name, n) for f, name, n, reason in long_functions([ROOT / p for p in HELD_LENGTH]) if not reason]
    assert not bare, f"functions over {LIMIT} lines without a 'Length:' reason in the docstring: {bare}"


if __name__ == "__main__":
    tree = [ROOT / "crackvision", ROOT / "sim"]
    rows = long_functions(tree)
    for f, name, n, reason in rows:
        print(f"{n:4d}  {f}:{name}{'  (reason given)' if reason else ''}")
    print(f"{len(rows)} functions over {LIMIT} lines, {sum(not r for *_, r in rows)} without a reason")
    uses = private_uses(tree)
    for f, line, use in uses:
        print(f"{f}:{line}: {use}")
    print(f"{len(uses)} private names used across modules")
