"""The import layering (pyproject.toml [tool.importlinter]) holds, and the check catches an upward import."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LINT = Path(sys.executable).with_name("lint-imports")


def _lint(root: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(LINT), "--no-cache", "--config", str(root / "pyproject.toml")],
        cwd=root, capture_output=True, text=True, timeout=120, env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"},
    )  # fmt: skip


def test_the_layering_holds():
    proc = _lint(ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "0 broken" in proc.stdout


@pytest.mark.parametrize(
    ("module", "planted", "contract"),
    [
        ("messages/types.py", "import deploy.cli", "the wire contract at the bottom"),
        ("services/common/geometry.py", "import services.planner.registry", "the shared home import nothing"),
        ("services/planner/node.py", "import services.capture.grasp", "no service imports"),
        ("sim/world.py", "import services.planner.registry", "the world process imports no service"),
    ],
)
def test_a_planted_upward_import_breaks_the_check(tmp_path, module, planted, contract):
    for part in ("messages", "services", "sim", "deploy"):
        shutil.copytree(ROOT / part, tmp_path / part, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    target = tmp_path / module
    target.write_text(target.read_text() + f"\n{planted}  # planted by the test\n")
    proc = _lint(tmp_path)
    assert proc.returncode != 0
    assert "BROKEN" in proc.stdout and contract in " ".join(proc.stdout.split())
