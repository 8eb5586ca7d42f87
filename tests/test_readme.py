"""Every ```python block of the README runs as written, so the library snippets stay true.

Fails when a block raises (an import moved, a signature changed, an assert in the
snippet no longer holds) or when the README loses its python blocks altogether.
"""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
_BLOCK = re.compile(r"^```python\n(.*?)^```", re.DOTALL | re.MULTILINE)


def _python_blocks() -> list[str]:
    return _BLOCK.findall(README.read_text())


def test_the_readme_has_python_snippets():
    assert len(_python_blocks()) >= 1


@pytest.mark.parametrize("index", range(len(_python_blocks())))
def test_readme_python_block_runs(index, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a snippet that writes files writes them here
    source = _python_blocks()[index]
    exec(compile(source, f"README.md python block {index}", "exec"), {"__name__": "__readme__"})


def test_the_module_map_names_every_module_of_the_package():
    """Fails when a module or subpackage is added, moved or renamed without the README's
    module map following (and when the map names one that no longer exists)."""
    package = README.parent / "drake_handmpc"
    text = README.read_text()
    start = text.index("## Module map")
    section = text[start:text.index("\n## ", start + 1)]
    names = {path.name for path in package.iterdir()
             if (path.suffix == ".py" and path.name != "__init__.py")
             or (path.is_dir() and (path / "__init__.py").exists())}
    missing = sorted(name for name in names if f"`{name}" not in section
                     and f"`{name.removesuffix('.py')}/" not in section)
    assert not missing, f"modules missing from the README's module map: {missing}"
    existing = {path.name for path in package.rglob("*.py")}
    named = set(re.findall(r"`([a-z_]+\.py)", section))
    stale = sorted(named - existing - {"make_humanoid.py"})  # the model script lives in models/
    assert not stale, f"the module map names modules that do not exist: {stale}"
