"""Shared fixtures: the repository's fixtures folder and the `flexmb` command-line binary
(the same Rust code, built by cargo; `crates/py/test.sh` builds it and sets FLEXMB_CLI)."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
FIXTURES = ROOT / "fixtures"


@pytest.fixture(scope="session")
def cli() -> Path:
    """The `flexmb` binary: $FLEXMB_CLI, else target/release/flexmb (built if missing)."""
    exe = os.environ.get("FLEXMB_CLI")
    if exe:
        return Path(exe)
    exe = ROOT / "target" / "release" / "flexmb"
    if not exe.exists():
        subprocess.run(["cargo", "build", "--release", "-p", "flexmb-cli"], cwd=ROOT, check=True)
    return exe


def run_cli(cli: Path, *args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([os.fspath(cli), *map(os.fspath, args)], cwd=cwd, capture_output=True, text=True)


@pytest.fixture
def satellite_coarse(tmp_path_factory) -> Path:
    """The satellite configuration with a coarse panel mesh (18 x 10 elements instead of
    36 x 20): the same structure, a tenth of the reduction's work."""
    d = tmp_path_factory.mktemp("satellite")
    src = FIXTURES / "satellite"
    (d / "panel.toml").write_text((src / "panel.toml").read_text().replace("nx = 36, ny = 20", "nx = 18, ny = 10"))
    assert "nx = 18, ny = 10" in (d / "panel.toml").read_text()
    for f in ("satellite.toml", "panel-gmsh.toml", "panel.msh"):
        shutil.copy(src / f, d / f)
    return d / "satellite.toml"
