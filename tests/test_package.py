"""The installed distribution: one top-level package, ``wheelplan``, whose subpackages are the repository's folders."""

import os
import shutil
import subprocess
import sys
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_the_wheel_holds_only_the_wheelplan_package(tmp_path):
    src = tmp_path / "src"  # a copy: building writes build/ and egg-info beside the sources
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".venv", ".git", "__pycache__", "*.nbi", "*.nbc", "build",
                                                             "*.egg-info", "test-output"))
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--quiet",
                    "--disable-pip-version-check", "-w", str(tmp_path), str(src)], check=True, capture_output=True)
    (wheel,) = tmp_path.glob("wheelplan-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"wheelplan"}
    for sub in ("steering", "maps", "planner", "planner/lattice", "api"):
        assert f"wheelplan/{sub}/__init__.py" in names
    assert not any(n.endswith((".pyc", ".nbi", ".nbc")) for n in names)


def test_the_public_names_import_from_the_namespace(tmp_path):
    # from an empty folder: the clone's parent may well hold a maps/ or steering/ folder of the user's own
    code = ("from wheelplan.steering import ReedsShepp; from wheelplan.planner import solve, Problem, Robot; "
            "from wheelplan.maps import Map; import importlib.util as u; "
            "print([u.find_spec(n) is None for n in ('steering', 'maps', 'planner', 'api')])")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[True, True, True, True]"  # the folders do not leak into site-packages as top-level names
