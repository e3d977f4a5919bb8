"""Packaging follows the folders (setup.py): the wheel holds every package of the tree, none listed
by hand, with the data files phasmid reads at run time."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
NOT_SHIPPED = {"tests", "benchmarks", "scripts", "docs"}


def _tree_packages() -> set[str]:
    out = set()
    for init in ROOT.rglob("__init__.py"):
        rel = init.parent.relative_to(ROOT)
        if rel.parts and rel.parts[0] not in NOT_SHIPPED and not rel.parts[0].startswith(".") and "build" not in rel.parts:
            out.add("phasmid." + ".".join(rel.parts))
    return out


def _copy_of_the_tree(dest: Path) -> Path:
    """The tracked files (with what is not committed yet), where a build's folders cannot litter the checkout."""
    listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                            capture_output=True, text=True, check=True).stdout
    for name in filter(None, listed.split("\0")):
        if (ROOT / name).is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, dest / name)
    return dest


def test_the_wheel_holds_every_package_of_the_tree_and_its_data_files(tmp_path):
    source = _copy_of_the_tree(tmp_path / "source")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path / "wheels"), str(source)],
                   check=True, capture_output=True, timeout=600)
    wheel = next((tmp_path / "wheels").glob("phasmid-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    packaged = {n.rsplit("/", 1)[0].replace("/", ".") for n in names if n.endswith("/__init__.py")}
    tree = _tree_packages()
    assert {"phasmid.services.view", "phasmid.api", "phasmid.services.legs.motor"} <= tree
    assert tree - packaged == set(), "packages of the tree missing from the wheel"
    for data in ("phasmid/services/dataflow.toml", "phasmid/cli/orchestration/deployments/packed.toml",
                 "phasmid/experiments/forward.toml", "phasmid/experiments/worlds/flat.toml"):
        assert data in names, data
