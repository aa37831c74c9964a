"""The README's layer table is the import rule: each layer imports only from those above it.

The rules are read from the table under "## Layout" in README.md (its rows
that name ``showrender/`` paths, top to bottom; paths in one row are one
layer), so the table a new engineer reads and the rule this test enforces
are one list. Every ``import`` of a showrender module is read with ``ast``,
at module level and inside functions (most of the package imports lazily,
inside the function that needs a module, so that ``showrender --help`` and
the readers start without torch), and one that reaches down the table fails
with the file, the line and the rule.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "showrender"

# Imports against the table that someone is moving today, as
# {(file, module): "issue and item"}. Remove an entry when its move lands:
# test_known_exceptions_still_exist fails for an entry that no longer matches an
# import, so none outlives its move. (Empty since issue 13's QLC+ converter move,
# which had formats/qlc_qxw.py import pipeline.playback and profiles, landed.)
KNOWN_EXCEPTIONS: dict[tuple[str, str], str] = {}


@dataclass(frozen=True)
class Layer:
    rank: int
    paths: tuple[str, ...]   # as the table writes them: "showrender/kernel/" or "showrender/errors.py"
    what: str


@dataclass(frozen=True)
class Import:
    file: str                # relative to the repository root
    line: int
    module: str              # the showrender module imported (a submodule where the name is one)
    in_function: bool


def read_layers(readme: str) -> list[Layer]:
    """The layer table of README.md's "## Layout" section, top to bottom."""
    section = readme.split("\n## Layout", 1)[1].split("\n## ", 1)[0]
    layers = []
    for row in section.splitlines():
        cells = [c.strip() for c in row.strip().strip("|").split("|")]
        if len(cells) != 2:
            continue
        paths = tuple(p for p in re.findall(r"`([^`]+)`", cells[0]) if p.startswith("showrender/"))
        if paths:
            layers.append(Layer(len(layers), paths, cells[1]))
    return layers


def layer_of(file: str, layers: list[Layer]) -> Layer | None:
    """The row whose path holds ``file`` (``showrender/formats/gdtf.py``); the longest path wins."""
    best, length = None, -1
    for layer in layers:
        for p in layer.paths:
            hit = file.startswith(p) if p.endswith("/") else file == p
            if hit and len(p) > length:
                best, length = layer, len(p)
    return best


def module_file(module: str) -> str | None:
    """``showrender.formats.gdtf`` -> ``showrender/formats/gdtf.py`` (a package: its __init__.py)."""
    rel = Path(*module.split("."))
    for cand in (rel.with_suffix(".py"), rel / "__init__.py"):
        if (ROOT / cand).is_file():
            return cand.as_posix()
    return None


def imports_of(source: str, file: str) -> list[Import]:
    """Every import of a showrender module in one file's source, with its line; ``from
    package import name`` counts as importing the submodule where ``name`` is one."""
    tree = ast.parse(source, file)
    here = file[:-3].replace("/", ".")
    package = here[: -len(".__init__")] if here.endswith(".__init__") else here.rsplit(".", 1)[0]
    found: list[Import] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            targets: list[str] = []
            if isinstance(child, ast.Import):
                targets = [a.name for a in child.names]
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:  # relative: from the file's own package upwards
                    parts = package.split(".")
                    parts = parts[: len(parts) - child.level + 1]
                    base = ".".join(parts + ([base] if base else []))
                targets = [f"{base}.{a.name}" if module_file(f"{base}.{a.name}") else base for a in child.names]
            for t in dict.fromkeys(targets):
                if t == "showrender" or t.startswith("showrender."):
                    found.append(Import(file, child.lineno, t, in_function))
            visit(child, inner)

    visit(tree, False)
    return found


def violations(imports: list[Import], layers: list[Layer]) -> list[str]:
    """One line per import that goes against the table: file, line, what and the rule."""
    out = []
    for imp in imports:
        source = layer_of(imp.file, layers)
        target_file = module_file(imp.module)
        target = layer_of(target_file, layers) if target_file else None
        if source is None or target is None:
            continue  # a file the table does not place is reported by test_every_module_has_a_layer
        if target.rank > source.rank and (imp.file, imp.module) not in KNOWN_EXCEPTIONS:
            where = "inside a function" if imp.in_function else "at module level"
            out.append(f"{imp.file}:{imp.line}: imports {imp.module} {where}, but {', '.join(source.paths)} "
                       f"(layer {source.rank + 1}) may import only from the layers above it, and "
                       f"{', '.join(target.paths)} is layer {target.rank + 1} (README.md, Layout)")
    return out


def package_files() -> list[str]:
    return sorted(p.relative_to(ROOT).as_posix() for p in PACKAGE.rglob("*.py"))


def all_imports() -> list[Import]:
    return [imp for f in package_files() for imp in imports_of((ROOT / f).read_text(encoding="utf-8"), f)]


LAYERS = read_layers((ROOT / "README.md").read_text(encoding="utf-8"))


def test_the_table_is_read():
    names = [p for layer in LAYERS for p in layer.paths]
    assert names[:3] == ["showrender/errors.py", "showrender/version.py", "showrender/kernel/"]
    assert "showrender/cli/" in names and len(LAYERS) >= 10
    for p in names:
        assert (ROOT / p).exists(), f"README.md layer table names {p}, which does not exist"


def test_every_module_has_a_layer():
    missing = [f for f in package_files() if layer_of(f, LAYERS) is None]
    assert not missing, f"not in README.md's layer table (add the folder to a row): {', '.join(missing)}"


def test_function_level_imports_are_read():
    imports = all_imports()
    inside = [i for i in imports if i.in_function]
    # the package imports lazily in about a hundred places: all of them are held to the table
    assert len(inside) > 80 and len(imports) - len(inside) > 100


def test_no_import_goes_against_the_table():
    bad = violations(all_imports(), LAYERS)
    assert not bad, "imports against the layer table:\n" + "\n".join(bad)


def test_known_exceptions_still_exist():
    seen = {(i.file, i.module) for i in all_imports()}
    stale = [f"{f} -> {m} ({why})" for (f, m), why in KNOWN_EXCEPTIONS.items() if (f, m) not in seen]
    assert not stale, "the move has landed: remove these from KNOWN_EXCEPTIONS:\n" + "\n".join(stale)


def test_an_import_down_the_table_is_named_with_file_line_and_rule():
    """The checker fails on a violation, at module level and inside a function; an import up the table passes."""
    source = ("import math\n\nfrom showrender.model.look import Fog\n\n\ndef f():\n"
              "    from showrender.checks import run\n    return run\n")
    imports = imports_of(source, "showrender/pipeline/fake.py")
    assert [(i.module, i.line, i.in_function) for i in imports] == [
        ("showrender.model.look", 3, False), ("showrender.checks.run", 7, True)]
    bad = violations(imports, LAYERS)
    assert len(bad) == 1
    assert bad[0].startswith("showrender/pipeline/fake.py:7: imports showrender.checks.run inside a function")
    assert "showrender/pipeline/ (layer 9) may import only from the layers above it" in bad[0]
    assert "showrender/checks/ is layer 11" in bad[0]
    # module level, and a relative import resolved from the file's package
    bad = violations(imports_of("from ..pipeline import render\n", "showrender/model/fake.py"), LAYERS)
    assert len(bad) == 1 and bad[0].startswith("showrender/model/fake.py:1: imports showrender.pipeline.render at module level")
