"""The wheel installs on its own: built from the tree, installed in a fresh venv, every module imports.

The fresh venv gets the project's dependencies from this environment's
site-packages (no network), but not the editable install: what imports is
what the wheel ships.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_ships_every_module_and_each_one_imports(tmp_path):
    # Build from a copy of the tracked sources: setuptools' build/ cache in the work tree could hold stale modules.
    src = tmp_path / "src"
    src.mkdir()
    for rel in ("pyproject.toml", "README.md", "sandbox", "scenarios"):
        (shutil.copytree if (ROOT / rel).is_dir() else shutil.copy2)(ROOT / rel, src / rel)
    for junk in src.rglob("__pycache__"):
        shutil.rmtree(junk)
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(dist), str(src)], check=True, capture_output=True, timeout=300)
    wheel = next(dist.glob("laneless_sandbox-*.whl"))
    shipped = sorted(n for n in zipfile.ZipFile(wheel).namelist() if n.startswith("sandbox/") and n.endswith(".py"))
    in_tree = sorted(str(p.relative_to(src)) for p in (src / "sandbox").rglob("*.py"))
    assert shipped == in_tree, set(in_tree) ^ set(shipped)

    # Reading recordings back (inspect, figures) needs rerun's table reader: a dependency, not an extra.
    meta = zipfile.ZipFile(wheel).read(next(n for n in zipfile.ZipFile(wheel).namelist()
                                            if n.endswith(".dist-info/METADATA"))).decode()
    required = [line.split(":", 1)[1].strip() for line in meta.splitlines()
                if line.startswith("Requires-Dist:") and "extra ==" not in line]
    assert any(r.replace(" ", "").startswith("rerun-sdk[catalog]") for r in required), required

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    site = Path(subprocess.check_output([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                        text=True).strip())
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-index", "-q",
                    str(wheel)], check=True, capture_output=True, timeout=300)
    modules = [n[: -len(".py")].replace("/", ".").removesuffix(".__init__") for n in shipped]
    modules = [m for m in modules if m != "sandbox.__main__"]
    code = ("import importlib, sandbox, sys\n"
            f"for m in {modules!r}: importlib.import_module(m)\n"
            "assert '/work' not in sandbox.__file__ or 'site-packages' in sandbox.__file__, sandbox.__file__\n"
            "print(sandbox.__version__, sandbox.__file__)")
    out = subprocess.run([str(py), "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr
    assert str(venv) in out.stdout
    cli = subprocess.run([str(venv / "bin" / "laneless"), "--version"], capture_output=True, text=True,
                         cwd=tmp_path, timeout=120)
    assert cli.returncode == 0 and cli.stdout.startswith("laneless "), cli.stderr
