"""Every local Ray start of the project goes through ``semi_gym.ray_cluster.init_local_ray``, which
advertises a loopback address (its test on a live instance: ``tests/semi_gym/test_rllib_backend.py``).

Checked on the source (``ast``, nothing imported): a ``ray.init(...)`` call anywhere in the
packages, benchmarks, examples or tests is either inside ``init_local_ray`` or joins a running
cluster (an ``address=`` argument); a bare ``ray.init()`` would advertise the machine's interface.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("semi_envs", "semi_reward", "semi_gym", "benchmarks", "examples", "tests")


def _ray_inits() -> list[tuple[str, int, str | None, set[str]]]:
    found = []
    for folder in FOLDERS:
        for path in sorted((ROOT / folder).rglob("*.py")):
            tree = ast.parse(path.read_text(), str(path))
            parents: dict[ast.AST, ast.AST] = {c: p for p in ast.walk(tree) for c in ast.iter_child_nodes(p)}
            for node in ast.walk(tree):
                f = getattr(node, "func", None)
                if isinstance(node, ast.Call) and isinstance(f, ast.Attribute) and f.attr == "init" \
                        and isinstance(f.value, ast.Name) and f.value.id == "ray":
                    up, function = node, None
                    while up in parents and function is None:
                        up = parents[up]
                        function = up.name if isinstance(up, ast.FunctionDef) else None
                    found.append((str(path.relative_to(ROOT)), node.lineno, function, {k.arg for k in node.keywords}))
    return found


def test_every_local_ray_start_is_init_local_ray():
    inits = _ray_inits()
    assert any(fn == "init_local_ray" for _, _, fn, _ in inits), "init_local_ray no longer calls ray.init"
    stray = [(p, line) for p, line, fn, kw in inits if fn != "init_local_ray" and "address" not in kw]
    assert not stray, f"ray.init outside init_local_ray (not on loopback): {stray}"


def test_init_local_ray_passes_the_loopback_address():
    (kw,) = [kw for _, _, fn, kw in _ray_inits() if fn == "init_local_ray"]
    assert "_node_ip_address" in kw
