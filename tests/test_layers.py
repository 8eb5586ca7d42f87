"""The package's layering, read from the source: the command layer sits on top, and no
module only forwards names that live elsewhere."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "drake_handmpc"
COMMAND_LAYER = ("drake_handmpc.cli", "drake_handmpc.experiments")
"""The command layer: ``cli.py`` (the ``drake-handmpc`` entry point) and the command
modules of ``experiments/``."""


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def in_command_layer(name: str) -> bool:
    return any(name == layer or name.startswith(layer + ".") for layer in COMMAND_LAYER)


MODULES = sorted(PACKAGE.rglob("*.py"))
BELOW_COMMANDS = [path for path in MODULES if not in_command_layer(module_name(path))]


def imported_names(tree: ast.Module, package: str) -> list[tuple[int, str]]:
    """(line, dotted name) of every import anywhere in the module (functions included),
    relative imports resolved against ``package``, and of every string constant that
    names a package module (an ``importlib`` target or a worker reference)."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            found += [(node.lineno, f"{base}.{alias.name}") for alias in node.names]
            found.append((node.lineno, base))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and \
                node.value.startswith("drake_handmpc."):
            found.append((node.lineno, node.value.split(":")[0]))
    return found


def test_the_command_layer_is_what_the_layer_names():
    # The two names are real: a typo here would make the next test pass vacuously.
    assert (PACKAGE / "cli.py").is_file() and (PACKAGE / "experiments" / "__init__.py").is_file()
    assert BELOW_COMMANDS and len(BELOW_COMMANDS) < len(MODULES)


@pytest.mark.parametrize("path", BELOW_COMMANDS, ids=lambda path: module_name(path))
def test_no_module_below_the_command_layer_imports_it(path):
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    offending = [f"line {line}: {target}"
                 for line, target in imported_names(ast.parse(path.read_text()), package)
                 if in_command_layer(target)]
    assert not offending, f"{name} imports the command layer: {offending}"


def only_forwards(tree: ast.Module) -> bool:
    """True for a module whose top level holds nothing but a docstring, imports and an
    ``__all__``: a module that re-exports names defined elsewhere."""
    body = list(tree.body)
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]
    kept = [node for node in body if not isinstance(node, (ast.Import, ast.ImportFrom)) and not (
        isinstance(node, (ast.Assign, ast.AnnAssign)) and any(
            isinstance(target, ast.Name) and target.id == "__all__"
            for target in (node.targets if isinstance(node, ast.Assign) else [node.target])))]
    imports = [node for node in body if isinstance(node, (ast.Import, ast.ImportFrom))]
    return bool(imports) and not kept


@pytest.mark.parametrize("path", [path for path in MODULES if path.name != "__init__.py"],
                         ids=lambda path: module_name(path))
def test_no_module_is_a_shim(path):
    """A module (not a package's ``__init__``) defines something; none only re-exports, and
    none forwards attribute access with a module ``__getattr__`` (PEP 562)."""
    tree = ast.parse(path.read_text())
    assert not only_forwards(tree), f"{module_name(path)} only re-exports other modules' names"
    forwarders = [node.lineno for node in tree.body
                  if isinstance(node, ast.FunctionDef) and node.name == "__getattr__"]
    assert not forwarders, f"{module_name(path)} forwards names with __getattr__ (line " \
                           f"{forwarders[0]})"


def test_the_shim_check_recognises_a_shim():
    # The check against a shim as it would be written, and against a module that defines
    # one thing, so the test above can fail.
    shim = ast.parse('"""Old home."""\nfrom drake_handmpc.walking.plan import Footstep\n'
                     '__all__ = ["Footstep"]\n')
    real = ast.parse('"""Home."""\nimport math\nTAU = 2 * math.pi\n')
    assert only_forwards(shim) and not only_forwards(real)


@pytest.mark.parametrize("path", MODULES, ids=lambda path: module_name(path))
def test_no_module_rewires_a_diagram(path):
    """Each input is connected once, by the part that owns its source: no module
    disconnects a port to connect another in its place."""
    calls = [node.lineno for node in ast.walk(ast.parse(path.read_text()))
             if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
             and node.func.attr == "Disconnect"]
    assert not calls, f"{module_name(path)} calls Disconnect (line {calls[0]})"
