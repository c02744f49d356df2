"""The CLI shell: help, and errors as one line on stderr."""

import subprocess
import sys

from crackvision.cli import main


def test_help_lists_commands(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "crackvision" in out.lower()


def test_unknown_command_is_a_usage_error(capsys):
    code = main(["no-such-command"])
    assert code == 2
    err = capsys.readouterr().err
    assert "no-such-command" in err and len(err.strip().splitlines()) == 1


def test_console_script_runs_as_module():
    r = subprocess.run([sys.executable, "-m", "crackvision", "--help"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "usage: crackvision" in r.stdout.lower()


def test_version(capsys):
    import crackvision

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"crackvision {crackvision.__version__}"
