"""docs/python.md against the package: its first examples run on a fresh clone with the
committed models (no training, no reproduce), the example script runs on them too, the stubs
match the extension's signatures, and pytest inside python/ tests the installed package
(issue 26, section 4)."""

from __future__ import annotations

import ast
import inspect
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pvrnn_hri as ph
from conftest import ROOT

DOC = ROOT / "docs" / "python.md"
STUBS = Path(ph.__file__).with_name("_core.pyi")


def start_here_blocks() -> list[str]:
    """The python blocks of the section "Start here" (the first section after the title)."""
    text = DOC.read_text()
    sections = re.split(r"^## ", text, flags=re.M)
    assert sections[1].startswith("Start here"), "docs/python.md must start from the models"
    return re.findall(r"```python\n(.*?)```", sections[1], flags=re.S)


def run_block(code: str, monkeypatch) -> dict:
    monkeypatch.chdir(ROOT)
    ns: dict = {"__name__": "docs_example"}
    exec(compile(code, str(DOC), "exec"), ns)
    return ns


def test_the_first_example_runs_on_the_committed_models(monkeypatch, capsys):
    blocks = start_here_blocks()
    first = blocks[0]
    assert first == re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)[0]
    assert "runs/" not in first and "reproduce" not in first
    ns = run_block(first, monkeypatch)
    committed = ROOT / ph.COMMITTED_MODELS
    assert sorted(ns["models"]) == ["flex", "mod", "rigid"]
    for profile, m in ns["models"].items():
        direct = ph.Model.load(committed / f"{profile}.bin").parameters()
        got = m.parameters()
        assert all(np.array_equal(got[k], direct[k]) for k in direct), profile
    assert ns["theta"].shape == (90, 12)
    out = capsys.readouterr().out
    assert re.search(r"^[ABC] \d+\.\d+", out, flags=re.M), out


def test_every_start_here_block_runs(monkeypatch, capsys):
    blocks = start_here_blocks()
    assert len(blocks) >= 2
    for code in blocks[1:]:
        run_block(code, monkeypatch)
    assert capsys.readouterr().out


def test_load_committed(tmp_path):
    models = ph.load_committed(ROOT)
    for profile, w in zip(ph.PROFILES, (0.01, 0.001, 0.0001)):
        m = models[profile]
        assert m.labels == ["A", "B", "C"] and m.n_joints == 12
        assert all(layer["w"] == w for layer in m.config()["network"]["layers"])
        # the committed file, bit for bit
        m.save(tmp_path / f"{profile}.bin")
        assert (tmp_path / f"{profile}.bin").read_bytes() == (
            ROOT / ph.COMMITTED_MODELS / f"{profile}.bin"
        ).read_bytes()
    assert list(ph.load_committed(ROOT, ["flex"])) == ["flex"]
    with pytest.raises(FileNotFoundError, match="repo: .*pass repo= the root"):
        ph.load_committed(tmp_path)


def test_the_fidelity50_models_of_the_docs_exist():
    """The path pattern docs/python.md gives for the confirmatory study's trainings."""
    raw = ROOT / "docs" / "fidelity50" / "raw"
    sweep = json.loads((raw / "sweep.json").read_text())
    done = [j for j in sweep["jobs"] if (raw / "train" / j["train_id"] / "run" / "model.bin").exists()]
    assert {j["profile"] for j in done} == {"rigid", "mod", "flex"}


def test_the_example_script_runs_on_the_committed_models(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "fig.png"
    script = ROOT / "python" / "examples" / "regress_b_against_c.py"
    r = subprocess.run(
        [sys.executable, str(script), "--steps", "25", "--out", str(out)],
        cwd=tmp_path, capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert out.stat().st_size > 10_000
    assert [line.split(":")[0].strip() for line in r.stdout.splitlines()[:3]] == list(ph.PROFILES)


def stub_signatures():
    """(qualified name, parameter names, defaults) of every function and method of the stubs
    (the first of overloads; properties and dunders left out)."""
    tree = ast.parse(STUBS.read_text())
    out = []

    def visit(fn: ast.FunctionDef, owner: str | None):
        if fn.name.startswith("__") and fn.name != "__init__":
            return
        if any(isinstance(d, ast.Name) and d.id == "property" for d in fn.decorator_list):
            return
        args = fn.args.args
        names = [a.arg for a in args]
        if names and names[0] == "self":
            names = names[1:]
        defaults = {a.arg: ast.literal_eval(d) for a, d in
                    zip(args[len(args) - len(fn.args.defaults):], fn.args.defaults)}
        qual = f"{owner}.{fn.name}" if owner else fn.name
        if qual not in [o[0] for o in out]:
            out.append((qual, names, defaults))

    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            visit(node, None)
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    visit(item, node.name)
    return out


def test_the_stubs_match_the_extension():
    from pvrnn_hri import _core

    checked = 0
    for qual, names, defaults in stub_signatures():
        owner, _, name = qual.rpartition(".")
        obj = getattr(getattr(_core, owner), name) if owner else getattr(_core, name)
        target = getattr(_core, owner) if name == "__init__" else obj
        sig = inspect.signature(target)
        params = [p for p in sig.parameters.values() if p.name != "self"]
        assert [p.name for p in params] == names, qual
        for p in params:
            if p.default is not inspect.Parameter.empty:
                assert defaults.get(p.name, "missing") == p.default, (qual, p.name)
        checked += 1
    assert checked >= 35


def test_mypy_strict_is_clean_on_the_examples(tmp_path):
    """The stubs type a user's script: the blocks of "Start here" and the example script pass
    `mypy --strict` (python/ci.sh installs mypy; skipped without it)."""
    pytest.importorskip("mypy")
    files = []
    for i, code in enumerate(start_here_blocks()):
        files.append(tmp_path / f"block{i}.py")
        files[-1].write_text(code)
    files.append(ROOT / "python" / "examples" / "regress_b_against_c.py")
    r = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-incremental",
                        *map(str, files)], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr


def test_pytest_inside_python_imports_the_installed_package():
    """`python -m pytest` in python/ (which puts python/ and its source folder pvrnn_hri/
    first on sys.path) finds tests/ and tests the installed package."""
    py = ROOT / "python"
    one = "tests/test_robot.py::test_from_urdf_equals_the_bundled_model"
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", one],
                       cwd=py, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "1 passed" in r.stdout, r.stdout + r.stderr
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        "--collect-only"], cwd=py, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "tests/test_robot.py::test_from_urdf_equals_the_bundled_model" in r.stdout
