"""The processes a command starts import the code it runs (deploy/cli.py, pin_code_root)."""

from __future__ import annotations

import os
import subprocess
import sys

from deploy import cli

WHERE = "import deploy; print(deploy.__file__)"


def _child_imports(cwd, env) -> str:
    out = subprocess.run([sys.executable, "-c", WHERE], cwd=cwd, env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_a_child_imports_the_commands_checkout_not_its_working_directorys(tmp_path):
    """Another checkout as the working directory (its own ``deploy`` package): a child started without the pin
    imports that one, with it the command's own."""
    (tmp_path / "deploy").mkdir()
    (tmp_path / "deploy" / "__init__.py").write_text("")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONSAFEPATH")}
    assert _child_imports(tmp_path, env) == str(tmp_path / "deploy" / "__init__.py")
    cli.pin_code_root(env)
    assert _child_imports(tmp_path, env) == str(cli.CODE_ROOT / "deploy" / "__init__.py")


def test_the_pin_keeps_other_paths_and_is_not_repeated():
    env = {"PYTHONPATH": os.pathsep.join(["/opt/extra", str(cli.CODE_ROOT)])}
    cli.pin_code_root(env)
    cli.pin_code_root(env)
    assert env["PYTHONPATH"].split(os.pathsep) == [str(cli.CODE_ROOT), "/opt/extra"]
    assert env["PYTHONSAFEPATH"] == "1"
