"""Packaging follows the folders: every package of the tree's top-level folders is found, under the
``phasmid`` namespace (``shared/`` is ``phasmid.shared``), none listed by hand; pyproject.toml
holds the rest (tests/test_packaging.py builds the wheel and checks it)."""

from pathlib import Path

from setuptools import find_packages, setup

ROOT = Path(__file__).resolve().parent
NOT_SHIPPED = {"tests", "benchmarks", "scripts", "docs", "build", "dist"}  # the repository's, not the distribution's
TOP = sorted(p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file() and p.name not in NOT_SHIPPED)

setup(
    packages=[f"phasmid.{name}" for name in find_packages(where=str(ROOT), include=[*TOP, *(f"{t}.*" for t in TOP)])],
    package_dir={f"phasmid.{t}": t for t in TOP},
)
