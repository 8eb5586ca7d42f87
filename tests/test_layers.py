"""The package's layering, read from the source: each package imports only itself and the
packages its ``__init__`` docstring declares (``May import: ...``), the declarations form
layers (no cycle), the command layer sits on top, and no module only forwards names that
live elsewhere."""

import ast
import re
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


# The declared layering: one ``May import:`` paragraph per package docstring.

PACKAGES = sorted(path.parent.name for path in PACKAGE.glob("*/__init__.py"))
DATA_PACKAGES = ("models",)
"""Packages of data only: ``drake_handmpc.models`` (the SDF files; ``models/`` at the top of
the repository, mapped in pyproject.toml)."""
TOP_LEVEL_MODULES = ("__init__.py", "cli.py")
"""The root (``__version__``, the lazy table of public names) and the entry point, both above
every package."""


def declared_imports(docstring: str) -> set[str]:
    """The packages a ``May import: a, b (why), c.`` paragraph names (``none``: no package)."""
    match = re.search(r"^May import: (.*?)(?:\n\n|\Z)", docstring, re.MULTILINE | re.DOTALL)
    assert match, "no 'May import:' paragraph"
    text = re.sub(r"\([^)]*\)", "", match.group(1).replace("\n", " ")).strip().rstrip(".")
    return set() if text.startswith("none") else {name.strip() for name in text.split(",")}


def declarations() -> dict[str, set[str]]:
    return {name: declared_imports(ast.get_docstring(ast.parse(
        (PACKAGE / name / "__init__.py").read_text())) or "") for name in PACKAGES}


def cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of ``graph`` (package -> the packages it may import) as a path, or None."""
    state: dict[str, int] = {}

    def visit(node, path):
        state[node] = 1
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 1:
                return path + [node, target]
            if target not in state and (found := visit(target, path + [node])):
                return found
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node, [])):
            return found
    return None


def test_the_top_level_holds_packages_and_the_entry_points_only():
    modules = sorted(path.name for path in PACKAGE.glob("*.py"))
    assert modules == sorted(TOP_LEVEL_MODULES), f"modules outside a package: {modules}"


def test_every_package_declares_known_packages_in_layers():
    declared = declarations()
    for name, targets in declared.items():
        unknown = targets - set(PACKAGES) - set(DATA_PACKAGES)
        assert not unknown, f"{name} declares unknown packages {sorted(unknown)}"
        assert name not in targets, f"{name} declares itself"
    assert cycle(declared) is None, f"the declared imports have a cycle: {cycle(declared)}"
    # The foundation imports nothing and the command layer may import every other package.
    assert declared["core"] == set()
    assert declared["experiments"] == set(PACKAGES) - {"experiments"}


def test_the_layer_checks_can_fail():
    assert cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert cycle({"a": {"b"}, "b": set()}) is None
    assert declared_imports("X.\n\nMay import: a, b (why, and\nhow), c.\n") == {"a", "b", "c"}
    assert declared_imports("May import: none (the foundation).") == set()


def root_defines(name: str) -> bool:
    """True for a name the root module itself defines (``__version__``, the errors), not one of
    its lazy names, which live in a package and count as an import of that package."""
    import drake_handmpc

    return name not in drake_handmpc._LAZY


def import_violations(name: str, source: str, allowed: set[str]) -> list[str]:
    """The imports of module ``name`` (dotted, in a package) outside its own package and
    ``allowed``."""
    package = name.rpartition(".")[0] if name.count(".") > 1 else name
    own = name.split(".")[1]
    offending = []
    for line, target in imported_names(ast.parse(source), package):
        parts = target.split(".")
        if parts[0] != "drake_handmpc" or len(parts) == 1 or parts[1] in (own, *allowed):
            continue
        top = parts[1]
        if not (PACKAGE / top).is_dir() and not (PACKAGE / f"{top}.py").is_file() \
                and top not in DATA_PACKAGES and root_defines(top):
            continue  # from drake_handmpc import __version__
        offending.append(f"line {line}: {target}")
    return offending


PACKAGED_MODULES = [path for path in MODULES if path.parent != PACKAGE]


@pytest.mark.parametrize("path", PACKAGED_MODULES, ids=lambda path: module_name(path))
def test_a_module_imports_its_package_and_the_declared_layers_below_only(path):
    name = module_name(path)
    own = name.split(".")[1]
    allowed = declarations()[own]
    if path.name == "__init__.py":
        name += ".__init__"  # relative imports resolve against the package itself
    offending = import_violations(name, path.read_text(), allowed)
    assert not offending, f"{module_name(path)} imports outside {own}'s declared " \
                          f"{sorted(allowed)}: {offending}"


def test_the_import_check_recognises_an_upward_import():
    source = ('"""Reaches up."""\nfrom drake_handmpc.running import x\n'
              'from drake_handmpc import __version__, run_closed_loop\n'
              'from .errors import ConfigError\n'
              'WORKER = "drake_handmpc.sweeps.workers:sleep"\n')
    assert import_violations("drake_handmpc.core.fake", source, set()) == [
        "line 2: drake_handmpc.running.x", "line 2: drake_handmpc.running",
        "line 3: drake_handmpc.run_closed_loop", "line 5: drake_handmpc.sweeps.workers"]
    assert import_violations("drake_handmpc.core.fake", source, {"running", "sweeps"}) == [
        "line 3: drake_handmpc.run_closed_loop"]


LONG_MODULE_LINES = 600


@pytest.mark.parametrize("path", MODULES, ids=lambda path: module_name(path))
def test_a_module_over_600_lines_says_why_at_its_top(path):
    """A long module is a choice made on purpose, stated in its docstring's first lines
    (``One module of about N lines on purpose: ...``)."""
    text = path.read_text()
    lines = text.count("\n")
    if lines <= LONG_MODULE_LINES:
        return
    top = "\n".join((ast.get_docstring(ast.parse(text)) or "").splitlines()[:5])
    assert "on purpose" in top, f"{module_name(path)} has {lines} lines and no reason at its top"


# Stage 1 (the walking planner) owns its fields: outside ``walking/`` code reaches it only
# through the planner's declared interface.

STAGE1_INTERFACE = {"period_s", "horizon_steps", "support_polygon_scale", "summary_keys",
                    "validate", "kind"}
"""What code outside ``walking/`` may read of a scenario's Stage-1 config (``*.mpc.X``)."""
STAGE1_FIELD_EXEMPT = {"drake_handmpc.core.config", "drake_handmpc.experiments.bench_mpc"}
"""Modules that may name Stage-1 fields: the LIPM MPC config's own module, and the
benchmark of its QP back ends (``bench-mpc`` times each ``solver`` on one QP sequence)."""


def stage1_field_uses(tree: ast.Module) -> list[str]:
    """``line: what`` of each read or write of ``<x>.mpc.<field>`` (field not in
    STAGE1_INTERFACE) and each ``MpcConfig(...)`` built with fields, in a module."""
    found = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Attribute)
                and node.value.attr == "mpc" and node.attr not in STAGE1_INTERFACE
                and not node.attr.startswith("_")):
            found.append(f"{node.lineno}: .mpc.{node.attr}")
        if (isinstance(node, ast.Call) and getattr(node.func, "id", None) == "MpcConfig"
                and (node.args or node.keywords)):
            found.append(f"{node.lineno}: MpcConfig(...)")
    return found


def test_the_stage1_field_check_finds_a_field_use():
    used = ast.parse("mpc = MpcConfig(solver=args.solver)\n"
                     "scenario.mpc = replace(scenario.mpc, terminal='none')\n"
                     "x = scenario.mpc.terminal\n")
    fine = ast.parse("t = scenario.mpc.period_s\nkeys = scenario.mpc.summary_keys()\n"
                     "m = MpcConfig()\n")
    assert [use.split(":")[0] for use in stage1_field_uses(used)] == ["1", "3"]
    assert not stage1_field_uses(fine)


@pytest.mark.parametrize("path", [path for path in MODULES
                                  if module_name(path).split(".")[1:2] != ["walking"]
                                  and module_name(path) not in STAGE1_FIELD_EXEMPT],
                         ids=lambda path: module_name(path))
def test_no_module_outside_walking_names_a_stage1_field(path):
    uses = stage1_field_uses(ast.parse(path.read_text()))
    assert not uses, f"{module_name(path)} reads or sets Stage-1 fields: {uses}"
