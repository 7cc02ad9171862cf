"""The set-up files agree: environment.yml names the same dependencies and bounds as pyproject.toml.

No conda client exists on the test machines, so the YAML is parsed and compared instead.
"""

import os
import re
import tomllib
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
# conda calls the torch package "pytorch"; everything else keeps its PyPI name.
CONDA_NAMES = {"pytorch": "torch"}
_REQ = re.compile(r"^\s*([A-Za-z0-9_.\-]+(?:\[[^\]]+\])?)\s*(.*)$")


def _split(requirement: str) -> tuple[str, str]:
    match = _REQ.match(requirement)
    assert match, f"cannot parse requirement {requirement!r}"
    name = match.group(1).lower().replace("_", "-")
    bounds = ",".join(sorted(part.strip() for part in match.group(2).split(",") if part.strip()))
    # conda writes `python=3.11`; pip writes `==`: compare both as the same bound
    bounds = re.sub(r"(?<![<>=!~])=(?!=)", "==", bounds)
    return name, bounds


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def _conda_requirements() -> tuple[dict[str, str], list]:
    env = yaml.safe_load((ROOT / "environment.yml").read_text())
    conda, pip = {}, []
    for entry in env["dependencies"]:
        if isinstance(entry, dict):
            for line in entry["pip"]:
                if line.startswith("-e"):
                    pip.append(line)
                else:  # a pip-only dependency: compared like the conda ones
                    name, bounds = _split(line)
                    conda[name] = bounds
            continue
        name, bounds = _split(entry)
        conda[CONDA_NAMES.get(name, name)] = bounds
    return conda, pip


def test_environment_yml_has_every_pyproject_dependency_with_the_same_bounds():
    conda, _ = _conda_requirements()
    wanted = dict(_split(req) for req in _pyproject()["project"]["dependencies"])
    for name, bounds in wanted.items():
        assert name in conda, f"{name} is in pyproject.toml but not in environment.yml"
        assert conda[name] == bounds, f"{name}: pyproject says {bounds!r}, environment.yml says {conda[name]!r}"
    extra = set(conda) - set(wanted) - {"python", "pip", "cpuonly"}
    assert not extra, f"environment.yml has dependencies pyproject.toml lacks: {sorted(extra)}"


def test_environment_yml_pins_python_311_cpu_torch_and_installs_the_package_editable():
    conda, pip = _conda_requirements()
    assert conda["python"] == "==3.11"
    assert _pyproject()["project"]["requires-python"] == ">=3.11"
    assert "cpuonly" in conda, "the conda environment must select the CPU build of pytorch"
    assert any(line.replace(" ", "").startswith("-e.") for line in pip), "the package must be installed editable via pip"


def test_makefile_installs_cpu_torch_first_and_never_torchvision():
    makefile = (ROOT / "Makefile").read_text()
    torch_at = makefile.index("pip install torch==2.13.0")
    package_at = makefile.index("pip install -e '.[dev]'")
    assert torch_at < package_at, "the CPU torch wheel must be installed before the package"
    assert "torchvision" not in makefile and "torchvision" not in (ROOT / "pyproject.toml").read_text()
    lo, hi = re.search(r'"torch>=([\d.]+),<([\d.]+)"', (ROOT / "pyproject.toml").read_text()).groups()
    version = (2, 13, 0)
    assert tuple(map(int, lo.split("."))) <= version < tuple(map(int, hi.split("."))), "torch 2.13.0 must satisfy the pyproject bound"


@pytest.mark.parametrize("pytest_rc, fails", [(0, False), (1, True), (5, True)])
def test_ci_runs_the_readme_test_command_and_fails_on_no_tests(tmp_path, pytest_rc, fails):
    """``.ci/run`` runs ``make test``; a stand-in for the venv's python exits with pytest's code."""
    import subprocess

    assert "make test" in (ROOT / ".ci" / "run").read_text() and "make test" in (ROOT / "README.md").read_text()
    fake = tmp_path / "python"
    fake.write_text(f"#!/bin/sh\necho \"pytest $*\"\nexit {pytest_rc}\n")
    fake.chmod(0o755)
    stamp = tmp_path / "installed"
    stamp.write_text("")  # newer than pyproject.toml: make does not build the venv
    env = {**os.environ, "MAKEFLAGS": f"PY={fake} STAMP={stamp}"}
    proc = subprocess.run(["bash", str(ROOT / ".ci" / "run")], capture_output=True, text=True, env=env, timeout=60)
    assert "pytest -m pytest" in proc.stdout  # the README's test command ran
    assert (proc.returncode != 0) == fails, (proc.returncode, proc.stderr)
    assert ("collected no tests (exit code 5)" in proc.stderr) == (pytest_rc == 5)
