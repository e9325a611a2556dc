"""The docs' promises: the README's install and solver list, the architecture's import map."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_readme_has_an_install_section_naming_every_extra():
    """Issue 16: the README had no `pip install` section."""
    readme = ROOT / "README.md"
    text = readme.read_text(encoding="utf-8")
    section = re.search(r"^## Install\n(.*?)^## ", text, re.M | re.S)
    assert section, "README.md has no '## Install' section"
    body = section.group(1)
    assert re.search(r"^pip install \.(\s|$)", body, re.M)
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    table = pyproject.split("[project.optional-dependencies]", 1)[1].split("\n[", 1)[0]
    extras = re.findall(r"^([A-Za-z][\w-]*)\s*=", table, re.M)
    assert extras
    for name in extras:
        assert f'".[{name}]"' in body or f"`{name}`" in body, name


def test_readme_names_every_solver_class_and_its_cli_name():
    """The README's solver list had left out SecantSolver (`secant`)."""
    import fpik_pin as fp

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Using the library", 1)[1].split("\n## ", 1)[0]
    for name, cls in fp.SOLVERS.items():
        assert f"`{cls.__name__}` (`{name}`" in section, name


# The module table of docs/architecture.md, held to the code's imports (ast only: no import
# of the package). `exceptions` and `checks` are the base any module may import; the doc says so.
ARCHITECTURE = ROOT / "docs" / "architecture.md"
PACKAGE = ROOT / "fpik_pin"
BASE_MODULES = {"exceptions", "checks"}


def _package_modules() -> dict[str, Path]:
    """Every module of fpik_pin by its dotted name under the package ("" for its __init__)."""
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


def _package_imports(path: Path, name: str, modules: dict[str, Path]) -> list[tuple[str, int]]:
    """(module, line) of each fpik_pin import in the file: top-level, function-local, typing-only.

    ``from fpik_pin.x import y`` counts as an import of ``x.y`` where y is a module, else of x.
    """
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [
                (a.name, node.lineno) for a in node.names if a.name.split(".")[0] == "fpik_pin"
            ]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: from the module's package up
                package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
                package = package[: len(package) - node.level + 1]
                base = ".".join(["fpik_pin", *package, *([node.module] if node.module else [])])
            elif (node.module or "").split(".")[0] == "fpik_pin":
                base = node.module
            else:
                continue
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.append(
                    (sub if sub.removeprefix("fpik_pin.") in modules else base, node.lineno)
                )
    names = [(m.removeprefix("fpik_pin").removeprefix("."), line) for m, line in found]
    return list(dict.fromkeys(names))  # one per module and line: `from x import a, b`


def _top_level_entries(cell: str) -> list[str]:
    """The names of a "may import" cell: each comma-separated entry's first word."""
    entries, depth, current = [], 0, ""
    for char in cell + ",":
        depth += (char == "(") - (char == ")")
        if char == "," and depth == 0:
            if current.strip() and current.strip() != "-":
                entries.append(current.split()[0].strip("`"))
            current = ""
        else:
            current += char
    return entries


def _module_rows() -> list[tuple[str, list[str], list[str]]]:
    """(row label, its module paths as written, may-import entries) of the Modules table."""
    section = ARCHITECTURE.read_text(encoding="utf-8").split("\n## Modules\n", 1)[1]
    rows = []
    for line in section.split("\n## ", 1)[0].splitlines():
        if not line.startswith("| `"):
            continue
        cells = line.strip().strip("|").split(" | ")
        label, folder, paths = cells[0].strip(), "", []
        for path in re.findall(r"`([^`]+)`", label):
            if "/" in path:
                folder = path.rstrip("/").rsplit("/", 1)[0] if not path.endswith("/") else ""
            paths.append(path if "/" in path or not folder else f"{folder}/{path}")
        rows.append((label, paths, _top_level_entries(cells[-1])))
    return rows


def test_architecture_module_table_lists_every_package_import():
    """A review found the "may import" column short of real imports in about 20 rows."""
    modules = _package_modules()
    rows = _module_rows()
    assert len(rows) > 50, "docs/architecture.md: the Modules table was not found"
    owner: dict[str, tuple[str, str | None, list[str]]] = {}  # module -> (label, folder, entries)
    failures = []
    for label, paths, entries in rows:
        for path in paths:
            if path.endswith("/"):
                folder = path.rstrip("/").replace("/", ".")
                members = [m for m in modules if m == folder or m.startswith(folder + ".")]
            else:
                folder = None
                dotted = path.removesuffix(".py").removesuffix("/__init__").replace("/", ".")
                members = [dotted] if dotted in modules else []
            if not members:
                failures.append(f"row {label}: {path} is no module of fpik_pin")
            for member in members:
                owner[member] = (label, folder, entries)
    for name, path in sorted(modules.items()):
        where = path.relative_to(ROOT).as_posix()
        label, folder, entries = owner.get(name, (None, None, []))
        for target, line in _package_imports(path, name, modules):
            if target in BASE_MODULES or target == name:
                continue
            if folder and (target == folder or target.startswith(folder + ".")):
                continue  # within the row's own package
            if name == "":  # fpik_pin/__init__.py re-exports; the doc says: anything but cli
                if target.split(".")[0] == "cli":
                    failures.append(f"{where}:{line} imports fpik_pin.cli")
                continue
            if label is None:
                failures.append(f"{where}:{line} imports fpik_pin.{target}, but no row is for it")
            elif "everything" not in entries and not any(
                target == e or target.startswith(e + ".") for e in entries
            ):
                failures.append(
                    f"{where}:{line} imports fpik_pin.{target}, which its row {label} does not "
                    f"list (may import: {', '.join(entries) or '-'})"
                )
    assert not failures, "docs/architecture.md, Modules table:\n" + "\n".join(failures)
