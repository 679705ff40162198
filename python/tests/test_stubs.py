"""The package's type stubs and docstrings: present, valid, and in step
with the native module and the detector registry."""

from __future__ import annotations

import ast
import inspect
import subprocess
import sys
from pathlib import Path

import nsrl
import nsrl.detect
import nsrl.envs
import nsrl.sb3
import nsrl.stat
from nsrl import _nsrl

PKG = Path(nsrl.__file__).parent
SRC = Path(__file__).resolve().parents[1]


def test_stubs_ship_with_the_package_and_parse():
    for name in ("_nsrl.pyi", "detect.pyi", "py.typed"):
        assert (PKG / name).exists(), name
    for p in PKG.glob("*.pyi"):
        ast.parse(p.read_text(), filename=str(p))


def test_native_stub_names_every_native_item():
    tree = ast.parse((PKG / "_nsrl.pyi").read_text())
    stubbed = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    stubbed |= {t.id for n in tree.body if isinstance(n, ast.AnnAssign) for t in [n.target] if isinstance(t, ast.Name)}
    native = {n for n in dir(_nsrl) if not n.startswith("__")} | {"__version__"}
    assert native - stubbed == set()
    # Every method of the native classes is in the stub too.
    for cls in ("Detector", "NativeEnv", "NativeVectorEnv"):
        node = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls)
        members = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
        public = {m for m in dir(getattr(_nsrl, cls)) if not m.startswith("_")}
        assert public - members == set(), cls


def test_detect_stub_is_generated_from_the_registry():
    gen = SRC / "tools" / "gen_stubs.py"
    r = subprocess.run([sys.executable, str(gen), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, "python/nsrl/detect.pyi is stale: run python python/tools/gen_stubs.py"
    assert (PKG / "detect.pyi").read_text() == (SRC / "nsrl" / "detect.pyi").read_text()


def test_every_public_item_has_a_docstring():
    missing = []
    for mod in (nsrl, nsrl.detect, nsrl.stat, nsrl.envs, nsrl.sb3):
        assert inspect.getdoc(mod), mod.__name__
        for name in getattr(mod, "__all__", []):
            obj = getattr(mod, name)
            if inspect.isclass(obj) or inspect.isfunction(obj):
                if not inspect.getdoc(obj):
                    missing.append(f"{mod.__name__}.{name}")
                if inspect.isclass(obj):
                    for m, v in vars(obj).items():
                        if (
                            not m.startswith("_")
                            and (inspect.isfunction(v) or isinstance(v, property))
                            and not inspect.getdoc(v)
                        ):
                            missing.append(f"{mod.__name__}.{name}.{m}")
    for name in dir(_nsrl):
        obj = getattr(_nsrl, name)
        if not name.startswith("__") and callable(obj) and not inspect.getdoc(obj):
            missing.append(f"_nsrl.{name}")
    assert missing == []


def test_stubs_match_the_runtime_and_the_package_type_checks(tmp_path):
    """mypy's stubtest: every stub's signatures against the installed
    package's runtime objects (and a mypy build of the package)."""
    r = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "nsrl"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Success: no issues found" in r.stdout
