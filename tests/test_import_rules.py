"""The import rules between the packages, checked on the source of every module (``ast``, nothing imported).

* ``semi_envs`` and ``semi_reward`` never import each other;
* the reward core (``semi_reward`` outside ``semi_reward/sb3`` and ``semi_reward/rllib``) never imports
  ``stable_baselines3``, ``ray`` or the applications (``semi_gym``);
* the arcade games (``semi_envs/arcade``) never import Fetch, ALE, ViZDoom, ``mujoco`` or ``ale_py``;
* the libraries (``semi_envs``, ``semi_reward``) never import ``semi_gym`` or ``benchmarks``;
* no module imports its own top-level package (``from semi_reward import X`` inside ``semi_reward``:
  import ``X`` from the module that defines it); a package's ``__init__`` may import its subpackages;
* no import circles between the modules of ``semi_envs``, ``semi_reward``, ``semi_gym`` and
  ``benchmarks`` (``from a import b`` counts as an import of ``a``, and of ``a.b`` where that is a module).

Every import counts: at module level, inside functions, under ``TYPE_CHECKING``, and relative ones.
"""

from __future__ import annotations

import ast
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("semi_envs", "semi_reward", "semi_gym")


@dataclass(frozen=True)
class Import:
    module: str  # the importing module, e.g. "semi_reward.wrappers.common"
    path: str  # its file, relative to the repository
    line: int
    name: str  # the module imported, absolute (relative imports resolved), e.g. "semi_reward.registry"


def _top(name: str) -> str:
    return name.split(".")[0]


def _within(name: str, *prefixes: str) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def imports_in(source: str, module: str, is_package: bool = False) -> list[tuple[int, str]]:
    """``(line, imported module)`` of every import statement in ``source`` (the module ``module``).

    ``from a import b`` counts as an import of ``a``; relative imports are made absolute.

    Example:
        >>> imports_in("from . import x\\ndef f():\\n    import numpy.linalg", "pkg.sub.mod")
        [(1, 'pkg.sub'), (3, 'numpy.linalg')]
    """
    package = module if is_package else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.append((node.lineno, name))
    return sorted(out)


def all_imports(root: Path = ROOT) -> Iterator[Import]:
    """Every import of every module of the packages under ``root``."""
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            rel = path.relative_to(root)
            parts = list(rel.with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            module = ".".join(parts[:-1] if is_package else parts)
            for line, name in imports_in(path.read_text(), module, is_package):
                yield Import(module, rel.as_posix(), line, name)


def import_graph(root: Path = ROOT, packages: tuple[str, ...] = (*PACKAGES, "benchmarks")) -> dict[str, set[str]]:
    """Module -> the modules of the same tree it imports (benchmarks' ``_report`` is ``benchmarks._report``)."""
    files = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            files[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    graph: dict[str, set[str]] = {m: set() for m in files}
    for module, (path, is_package) in files.items():
        source = path.read_text()
        for _, name in imports_in(source, module, is_package):
            graph[module] |= {n for n in (name, f"benchmarks.{name}") if n in files and n != module}
        for node in ast.walk(ast.parse(source)):  # `from a import b` where a.b is a module
            if isinstance(node, ast.ImportFrom):
                (_, base), = imports_in(ast.unparse(node), module, is_package)  # relative -> absolute
                graph[module] |= {f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in files} - {module}
    return graph


def import_circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(circles)


def test_no_import_circles():
    graph = import_graph()
    assert {"semi_gym.explore", "semi_reward.base", "benchmarks.bench_training"} <= set(graph)
    assert "semi_gym.run_config" in graph["semi_gym.explore"]
    circles = import_circles(graph)
    assert not circles, "import circles (move what both sides need into a module of its own):\n  " + "\n  ".join(
        " <-> ".join(c) for c in circles)


def test_circles_are_found_however_they_import(tmp_path):
    sources = {
        "semi_gym/__init__.py": "",
        "semi_gym/a.py": "def f():\n    from semi_gym import b\n",  # inside a function, as a module
        "semi_gym/b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from semi_gym.a import f\n",
        "semi_gym/c.py": "import semi_gym.a\n",  # into the circle, not part of it
        "semi_reward/__init__.py": "",
        "semi_reward/x.py": "from .y import g\n",
        "semi_reward/y.py": "from . import x\n",
        "semi_envs/__init__.py": "",
        "benchmarks/_report.py": "import bench\n",
        "benchmarks/bench.py": "from _report import RESULTS\n",
    }
    for rel, text in sources.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    assert import_circles(import_graph(tmp_path)) == [
        ["benchmarks._report", "benchmarks.bench"], ["semi_gym.a", "semi_gym.b"], ["semi_reward.x", "semi_reward.y"]]


def _reward_core(module: str) -> bool:
    return _within(module, "semi_reward") and not _within(module, "semi_reward.sb3", "semi_reward.rllib")


def _self_import(imp: Import) -> bool:
    # `import semi_reward` / `from semi_reward import X` inside semi_reward, except in its own __init__
    return imp.name == _top(imp.module) and imp.module != _top(imp.module)


#: rule -> (applies to the importing module, forbidden import)
RULES: dict[str, tuple[Callable[[str], bool], Callable[[Import], bool]]] = {
    "semi_envs never imports semi_reward": (
        lambda m: _within(m, "semi_envs"), lambda i: _within(i.name, "semi_reward")),
    "semi_reward never imports semi_envs": (
        lambda m: _within(m, "semi_reward"), lambda i: _within(i.name, "semi_envs")),
    "the reward core never imports stable_baselines3, ray or the apps": (
        _reward_core, lambda i: _within(i.name, "stable_baselines3", "ray", "semi_gym")),
    "the arcade games never import Fetch, ALE, ViZDoom, mujoco or ale_py": (
        lambda m: _within(m, "semi_envs.arcade"),
        lambda i: _within(i.name, "semi_envs.fetch", "semi_envs.ale", "semi_envs.vizdoom", "vizdoom", "mujoco",
                          "ale_py", "gymnasium_robotics")),
    "the libraries never import semi_gym or benchmarks": (
        lambda m: _within(m, "semi_envs", "semi_reward"), lambda i: _within(i.name, "semi_gym", "benchmarks")),
    "no module imports its own top-level package": (lambda m: True, _self_import),
}


def violations(rule: str, root: Path = ROOT) -> list[str]:
    applies, forbidden = RULES[rule]
    return [f"{i.path}:{i.line} imports {i.name}" for i in all_imports(root) if applies(i.module) and forbidden(i)]


@pytest.mark.parametrize("rule", list(RULES))
def test_import_rule(rule):
    bad = violations(rule)
    assert not bad, (f"{rule}, but:\n  " + "\n  ".join(bad) + "\nFix: import the name from the module that "
                     "defines it (e.g. semi_reward.registry for make_reward), or move the code to the layer "
                     "allowed to import it (the SB3/RLlib integrations, semi_gym).")


def test_every_package_is_read():
    modules = {i.module for i in all_imports()}
    for expected in ("semi_envs.arcade.engine", "semi_reward.wrappers.common", "semi_reward.sb3.vec_env",
                     "semi_gym.explore"):
        assert expected in modules


def test_the_rules_catch_each_kind_of_forbidden_import(tmp_path):
    sources = {
        "semi_reward/__init__.py": "from semi_reward import base\n",  # a package's own subpackage: allowed
        "semi_reward/base.py": "def f():\n    import stable_baselines3\n",
        "semi_reward/wrappers/__init__.py": "",
        "semi_reward/wrappers/common.py": "from .. import make_reward\n",
        "semi_reward/sb3/vec_env.py": "import stable_baselines3\n",  # the SB3 integration may
        "semi_envs/arcade/games/paddle.py": "from semi_envs.fetch import rgbd\nimport semi_reward.validation\n",
        "semi_envs/play.py": "import semi_gym.explore\n",
        "semi_gym/explore.py": "from semi_reward import make_reward\nimport semi_envs\n",  # the apps may
    }
    for rel, text in sources.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    found = {rule: violations(rule, tmp_path) for rule in RULES}
    assert found == {
        "semi_envs never imports semi_reward": ["semi_envs/arcade/games/paddle.py:2 imports semi_reward.validation"],
        "semi_reward never imports semi_envs": [],
        "the reward core never imports stable_baselines3, ray or the apps": [
            "semi_reward/base.py:2 imports stable_baselines3"],
        "the arcade games never import Fetch, ALE, ViZDoom, mujoco or ale_py": [
            "semi_envs/arcade/games/paddle.py:1 imports semi_envs.fetch"],
        "the libraries never import semi_gym or benchmarks": ["semi_envs/play.py:1 imports semi_gym.explore"],
        "no module imports its own top-level package": ["semi_reward/wrappers/common.py:1 imports semi_reward"],
    }


def test_no_library_module_is_long_without_saying_why():
    """A module over 500 lines states in its opening docstring why it is one module ("Why it is long:")."""
    long_ones = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            text = path.read_text()
            if len(text.splitlines()) > 500:
                long_ones[path.relative_to(ROOT).as_posix()] = "Why it is long:" in (ast.get_docstring(ast.parse(text)) or "")
    assert long_ones, "the tree has long modules, each saying why (the check reads them)"
    assert all(long_ones.values()), f"over 500 lines without a reason: {[p for p, ok in long_ones.items() if not ok]}"


def test_the_reward_contract_is_small():
    """IntrinsicReward's public methods and the two hooks a new reward implements: at most 60 lines of
    signatures and one-line docstrings."""
    tree = ast.parse((ROOT / "semi_reward" / "base.py").read_text())
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "IntrinsicReward")
    tree_saved = ast.parse((ROOT / "semi_reward" / "saved_state.py").read_text())
    saved = next(n for n in tree_saved.body if isinstance(n, ast.ClassDef) and n.name == "SavedState")
    surface = []
    for node in [*cls.body, *saved.body]:
        if isinstance(node, ast.FunctionDef) and (not node.name.startswith("_") or node.name in ("_score", "_loss")):
            returns = f" -> {ast.unparse(node.returns)}" if node.returns else ""
            doc = (ast.get_docstring(node) or "").split("\n")[0]
            assert doc, f"{node.name} has no docstring"
            surface.append((node.name, f"def {node.name}({ast.unparse(node.args)}){returns}:", doc))
    names = {name for name, _, _ in surface}
    assert {"score", "observe", "score_and_observe", "update", "save", "load", "_score", "_loss"} <= names
    assert 2 * len(surface) <= 60, [name for name, _, _ in surface]


def test_no_private_name_crosses_a_module_boundary():
    """``from our_module import _private`` outside that module: the name is the other module's detail."""
    bad = []
    for package in (*PACKAGES, "benchmarks"):
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in PACKAGES:
                    bad += [f"{path.relative_to(ROOT)}:{node.lineno} imports {a.name} from {node.module}"
                            for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
    assert not bad, "\n".join(bad)


def test_the_test_folders_mirror_the_packages():
    """``tests/<package>/<sub>/`` exists only where ``<package>/<sub>/`` does: a test sits beside the
    modules it tests, in the same folder structure."""
    root = Path(__file__).resolve().parent
    repo = root.parent
    folders = [p for p in root.rglob("*") if p.is_dir() and p.name != "__pycache__" and p.relative_to(root).parts[0].startswith("semi_")]
    assert folders, "no test folders found"
    orphans = [str(p.relative_to(root)) for p in folders if not (repo / p.relative_to(root)).is_dir()]
    assert not orphans, f"test folders without a package folder of the same path: {orphans}"
    modules = [m for package in ("semi_envs", "semi_reward", "semi_gym") for m in (repo / package).rglob("*.py")]
    stems = [m.stem for m in modules]
    for module in modules:
        if stems.count(module.stem) > 1 or module.stem.startswith("_"):
            continue  # a name several modules share (envs, game): the test's folder says which
        rel = module.relative_to(repo)
        twin = root / rel.parent / f"test_{module.stem}.py"
        for found in root.rglob(f"test_{module.stem}.py"):
            assert found == twin, f"tests of {rel} belong in {twin.relative_to(repo)}, not {found.relative_to(repo)}"
