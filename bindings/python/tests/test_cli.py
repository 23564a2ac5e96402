"""`python -m aero` runs the aero CLI (the wheel ships it inside the package; a source tree uses
`target/release/aero`)."""

import os
import subprocess
import sys

import pytest

import aero
from aero import __main__ as cli


def _cli_available():
    try:
        cli.cli_path()
    except FileNotFoundError:
        return False
    return True


@pytest.mark.skipif(not _cli_available(), reason="no aero CLI built (cargo build --release)")
def test_python_m_aero_forwards_arguments_and_exit_code():
    package_dir = os.path.dirname(os.path.dirname(aero.__file__))
    env = {**os.environ, "PYTHONPATH": package_dir}
    out = subprocess.run([sys.executable, "-m", "aero", "--version"], env=env,
                         capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["aero", aero.version()]
    bad = subprocess.run([sys.executable, "-m", "aero", "evaluate", "--particles", "many"],
                         env=env, capture_output=True, text=True)
    assert bad.returncode == 2 and "--particles" in bad.stderr


def test_missing_cli_is_a_clear_error(monkeypatch, capsys):
    monkeypatch.setattr(os.path, "isfile", lambda _path: False)
    assert cli.main(["--version"]) == 127
    assert "the aero CLI is not installed" in capsys.readouterr().err
