"""The README's promises a newcomer acts on: how to install, and each extra named."""

from __future__ import annotations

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
