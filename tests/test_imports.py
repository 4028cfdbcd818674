"""Import contracts: every module imports alone in a fresh interpreter; no package has an import cycle; no
module imports a private name (``_x``) of a module outside its own package.

The import graph is read from the source with :mod:`ast` (nothing is imported). Every import of a module of the
package counts as an edge: top-level ones, lazy ones inside functions, and those under ``if TYPE_CHECKING:``
(an annotation-only import is still a dependency of the design, and the cycles it closes are the ones that
become real as soon as someone needs the name at run time). ``from .pkg import name`` is an edge to the
submodule ``pkg.name`` when that is a module, else to ``pkg``. The implicit import of a module's parent
packages is not an edge (every module would otherwise depend on its package ``__init__``).
"""
from __future__ import annotations

import ast
import importlib.util
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def package_modules(package: str) -> dict[str, Path]:
    """Every module of ``package`` (dotted name -> source file), packages by their ``__init__.py``."""
    root = REPO / package.replace(".", "/")
    modules = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(REPO).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        modules[".".join(parts)] = path
    return modules


def _imported_names(tree: ast.AST, module: str, is_package: bool) -> list[tuple[str, str | None]]:
    """``(module, name)`` of every import statement in ``tree``, relative imports resolved (``name`` is the
    imported name of a ``from ... import name``, else ``None``)."""
    here = module.split(".") if is_package else module.split(".")[:-1]
    found: list[tuple[str, str | None]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(alias.name, None) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found += [(target, alias.name) for alias in node.names]
    return found


def _package_of(module: str, modules: dict[str, Path]) -> str:
    """The package a module belongs to: itself for a package (``__init__.py``), else its parent."""
    return module if modules[module].name == "__init__.py" else module.rpartition(".")[0]


def private_imports(package: str) -> list[str]:
    """Every ``from M import _name`` (or import of a private module ``_m``) in ``package`` whose target ``M`` is
    a module of ``package`` outside the importing module's own package, as ``"importer: M._name"``."""
    modules = package_modules(package)
    found = []
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for target, imported in _imported_names(tree, name, path.name == "__init__.py"):
            if imported is not None and f"{target}.{imported}" in modules:
                target, imported = f"{target}.{imported}", None
            if target not in modules:
                continue
            private = (imported or "").startswith("_") or any(
                part.startswith("_") for part in target.split(".") if part != "__init__")
            if private and _package_of(target, modules) != _package_of(name, modules):
                found.append(f"{name}: {target}" + (f".{imported}" if imported else ""))
    return found


def import_graph(package: str) -> dict[str, set[str]]:
    """The intra-package import graph of ``package``: module -> the modules of ``package`` it imports."""
    modules = package_modules(package)
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for target, imported in _imported_names(tree, name, path.name == "__init__.py"):
            if imported is not None and f"{target}.{imported}" in modules:
                target = f"{target}.{imported}"
            while target and target not in modules:  # `import pkg.mod.attr` style: the longest module prefix
                target = target.rpartition(".")[0]
            if target and target != name:
                graph[name].add(target)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as ``[a, b, ..., a]``, or ``None`` when it has none (iterative depth-first search)."""
    state: dict[str, int] = {}  # 1 on the current path, 2 finished
    for root in sorted(graph):
        if state.get(root):
            continue
        path, stack = [root], [iter(sorted(graph[root]))]
        state[root] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            elif not state.get(nxt):
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(sorted(graph.get(nxt, ()))))
    return None


def test_find_cycle_reports_the_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]


def test_import_graph_resolves_relative_lazy_and_type_checking_imports(tmp_path, monkeypatch):
    pkg = tmp_path / "toy"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from .a import _g, f\n")
    (pkg / "a.py").write_text("def f():\n    from .sub import b\n\n\ndef _g():\n    pass\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "b.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ..a import f\n")
    (pkg / "sub" / "c.py").write_text("import toy.a\nfrom toy.a import _g\n")
    monkeypatch.setattr(sys.modules[__name__], "REPO", tmp_path)
    graph = import_graph("toy")
    assert graph == {"toy": {"toy.a"}, "toy.a": {"toy.sub.b"}, "toy.sub": set(), "toy.sub.b": {"toy.a"},
                     "toy.sub.c": {"toy.a"}}
    assert find_cycle(graph) == ["toy.a", "toy.sub.b", "toy.a"]
    assert private_imports("toy") == ["toy.sub.c: toy.a._g"]  # toy/__init__.py is in a's own package


@pytest.mark.parametrize("package", ["dtqp", "railmodels"])
def test_no_import_cycles(package):
    cycle = find_cycle(import_graph(package))
    assert cycle is None, f"{package} has an import cycle: {' -> '.join(cycle)}"


@pytest.mark.parametrize("package", ["dtqp", "railmodels"])
def test_no_private_names_imported_from_other_packages(package):
    found = private_imports(package)
    assert not found, "private names imported from outside the importer's package:\n" + "\n".join(found)


#: Run in a fresh interpreter: import the third-party modules given, then fork one child per module of ours to
#: import it (so each child starts with none of our modules loaded), and print the failures as JSON. The children
#: share a bytecode cache in a temporary folder (also where the environment turns bytecode files off), so each
#: of our sources is compiled once, not once per child.
_FORK_DRIVER = """
import importlib, json, os, sys, tempfile
preload, modules, ours = (json.loads(a) for a in sys.argv[1:4])
sys.dont_write_bytecode, sys.pycache_prefix = False, tempfile.mkdtemp(prefix="dtqp-imports-")
for name in preload:
    try:
        importlib.import_module(name)
    except Exception:
        pass
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ours)
if loaded:
    sys.exit(f"the preloaded packages imported modules of ours: {loaded}")
failures = []
for module in modules:
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        try:
            importlib.import_module(module)
            code, message = 0, ""
        except BaseException as exc:
            code, message = 1, f"{type(exc).__name__}: {exc}"
        os.write(write, message.encode()[:60000])
        os._exit(code)
    os.close(write)
    with os.fdopen(read, "rb") as pipe:
        message = pipe.read().decode()
    if os.waitpid(pid, 0)[1]:
        failures.append(f"{module}: {message or 'the child process failed'}")
print(json.dumps(failures))
"""
_OURS = ("dtqp", "railmodels")


def _third_party_modules(package: str) -> list[str]:
    """The third-party modules (submodules included, in import order) that ``import package`` loads in a fresh
    interpreter."""
    code = f"import json, sys, {package}; print(json.dumps(list(sys.modules)))"
    run = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    return [m for m in json.loads(run.stdout) if m.split(".")[0] not in (*_OURS, "__main__")]


def _import_alone(module: str) -> str:
    """``""`` if ``import module`` succeeds in a fresh interpreter, else the last line of its error."""
    run = subprocess.run([sys.executable, "-c", f"import {module}"], cwd=REPO, capture_output=True, text=True,
                         timeout=300)
    return f"{module}: {run.stderr.strip().splitlines()[-1]}" if run.returncode else ""


def imports_alone(package: str, modules: list[str]) -> list[str]:
    """The modules of ``modules`` that fail to import alone, each with its error. Each is imported in a process
    of its own that has loaded none of our modules: forked (where the OS can) from an interpreter that has
    imported only the third-party modules ``package`` loads, which saves starting and loading them once per
    module; else a fresh interpreter per module."""
    if not hasattr(os, "fork"):
        with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            return [f for f in pool.map(_import_alone, modules) if f]
    args = [json.dumps(a) for a in (_third_party_modules(package), modules, list(_OURS))]
    run = subprocess.run([sys.executable, "-c", _FORK_DRIVER, *args], cwd=REPO, capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.strip().splitlines()[-1])


def test_imports_alone_reports_a_module_that_needs_another_first(tmp_path, monkeypatch):
    pkg = tmp_path / "toy"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("import sys\nVALUE = 1\n")
    (pkg / "b.py").write_text("import sys\nVALUE = sys.modules['toy.a'].VALUE\n")  # works only after toy.a
    monkeypatch.setattr(sys.modules[__name__], "REPO", tmp_path)
    monkeypatch.setattr(sys.modules[__name__], "_OURS", ("toy",))
    failures = imports_alone("toy", ["toy", "toy.a", "toy.b"])
    assert len(failures) == 1 and failures[0].startswith("toy.b: KeyError"), failures


@pytest.mark.parametrize("package", ["dtqp", "railmodels"])
def test_every_module_imports_alone(package):
    """Each module in a process of its own with none of our modules loaded (a module that only imports after
    another one fails here); ``__main__`` modules are scripts, run by :func:`test_command_line_modules_run`."""
    if importlib.util.find_spec(package) is None:
        pytest.skip(f"{package} is not installed")
    modules = [m for m in package_modules(package) if not m.endswith("__main__")]
    failures = imports_alone(package, modules)
    assert not failures, "modules that do not import alone:\n" + "\n".join(failures)


@pytest.mark.parametrize("module", ["railmodels", "railmodels.cli"])
def test_command_line_modules_run(module):
    run = subprocess.run([sys.executable, "-m", module, "--help"], cwd=REPO, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0 and "rail-codesign" in run.stdout, run.stderr
