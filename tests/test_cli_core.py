"""The CLI shell: help, completion, and errors as one line on stderr."""

import inspect
import re
import subprocess
import sys
from pathlib import Path

import pytest
from cli_helpers import console, one_error_line

from crackvision.cli import main

ROOT = Path(__file__).resolve().parents[1]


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


# ---------------------------------------------------------------- the help lists every option (typer)

# Each command's --help rows as they must read (option and metavar), in order: written from the commands'
# documented interface (README, docs), independent of how the parser is declared.
HELP_ROWS = {
    "simulate": ["--out DIR", "--a A", "--b B", "--N N", "--kappa KAPPA", "--ensemble K", "--jobs N",
                 "--scheduler ADDRESS", "--seeds M", "--size L", "--rng-seed SEED",
                 "--directions {uniform,orthogonal}", "--stop {residual,paper}", "--tol TOL", "--fixed-topology",
                 "--max-cycles N", "--from FILE", "--snapshot-every K", "--animate", "--tau DEG", "--gamma GAMMA",
                 "--eta ETA", "--hausdorff / --no-hausdorff", "--metrics-every K", "--hausdorff-every K",
                 "-q, --quiet", "--max-minutes MIN", "--max-memory GB"],
    "measure": ["PHOTO", "--json", "--geojson FILE", "--geojson-nodes FILE", "--geojson-edges FILE", "--csv FILE",
                "--overlay FILE", "--preset NAME", "--cracks POLARITY", "--scale UNITS", "--roi FILE", "--tau DEG",
                "--r-min LENGTH", "--eps-p EPS", "--n-boot K", "--max-pixels N", "--network LEVEL", "--scene KIND",
                "--traced", "--results FILE.csv", "--outputs DIR", "--overlays", "--retry-failed", "--jobs N",
                "--scheduler ADDRESS"],
    "compare": ["SOURCE", "--json", "--plot FILE", "--preset NAME", "--cracks POLARITY", "--scale UNITS",
                "--tau DEG", "--n-boot K", "--systematics"],
}


def _help_rows(text: str) -> dict[str, str]:
    """The rows of a --help: the option (or argument) column -> its help text, whitespace joined."""
    rows, name, table = {}, None, False
    for line in text.splitlines():
        if re.match(r"^\S.*:$", line):  # a heading: the tables are Arguments and Options
            table, name = line.lower() in ("arguments:", "options:"), None
            continue
        m = re.match(r"^  (\S.*?)(?:  +(\S.*))?$", line)
        if table and m:
            name = m.group(1)
            rows[name] = m.group(2) or ""
        elif name is not None and line.startswith("    ") and line.strip():
            rows[name] += " " + line.strip()
        elif not line.strip():
            name = None
    return rows


def _stated(value) -> str:
    """How a help text states a default: 0.05, 1 (for 1.0), 1000, 100000000, balanced."""
    return f"{value:g}" if isinstance(value, float) else str(value)


@pytest.mark.parametrize("command", list(HELP_ROWS))
def test_help_lists_every_option_with_its_metavar_and_default(command, capsys):
    import crackvision.cli as cli

    assert main([command, "--help"]) == 0
    rows = _help_rows(capsys.readouterr().out)
    names = [r.split(" <")[0] for r in rows if r != "-h, --help"]  # an argument's row may add its type
    assert names == HELP_ROWS[command]
    assert all(rows[r].strip() for r in rows), "every row has a help text"
    # one row per keyword argument of the command's function, and the default it states is the function's
    params = inspect.signature(getattr(cli, command)).parameters
    assert len(params) == len(HELP_ROWS[command])
    for (row, text), p in zip(((r, t) for r, t in rows.items() if r != "-h, --help"), params.values()):
        if p.default is not inspect.Parameter.empty and p.default is not None and not isinstance(p.default, bool):
            assert re.search(rf"Default {re.escape(_stated(p.default))}\b", text), (row, p.name, p.default, text)


def test_shell_completion_script_and_candidates(capsys, monkeypatch):
    # typer detects the shell from the processes above it: run the command from a bash (the "; true" keeps bash
    # from replacing itself by the command), as a user's terminal would
    proc = subprocess.run(["bash", "-c", f"'{sys.executable}' -m crackvision --show-completion; true"],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    script = proc.stdout
    assert "complete " in script and "_CRACKVISION_COMPLETE=complete_bash" in script
    monkeypatch.setenv("_CRACKVISION_COMPLETE", "complete_bash")
    for words, cword, expected in (("crackvision me", 1, ["measure"]), ("crackvision measure --pre", 2, ["--preset"]),
                                   ("crackvision measure --preset ", 3, ["fast", "balanced", "accurate"]),
                                   ("crackvision simulate --stop ", 3, ["residual", "paper"])):
        monkeypatch.setenv("COMP_WORDS", words)
        monkeypatch.setenv("COMP_CWORD", str(cword))
        assert main([]) == 0
        assert capsys.readouterr().out.split() == expected


@pytest.mark.parametrize("argv, command, named", [
    (["simulate", "--out", "{t}/run", "--directions", "diagonal"], "simulate", "'diagonal'"),  # a bad choice
    (["simulate", "--out", "{t}/run", "--stop", "never"], "simulate", "'never'"),
    (["measure", "{t}/x.png", "--bogus"], "measure", "--bogus"),  # an unknown option
    (["compare", "a", "b", "--no-such", "1"], "compare", "--no-such"),
    (["measure"], "measure", "PHOTO"),  # a missing argument
    (["simulate"], "simulate", "--out"),  # a missing option
    (["measure", "{t}/x.png", "--n-boot", "many"], "measure", "--n-boot"),  # a bad number
    (["simulate", "--out", "{t}/run", "--kappa", "0.5,x"], "simulate", "'0.5,x'"),  # a bad number in a sweep
    (["simulate", "--out", "{t}/run", "--seeds"], "simulate", "--seeds"),  # an option without its value
    (["simulate", "--out", "{t}/run", "extra"], "simulate", "extra"),  # an argument the command has not
])
def test_usage_errors_are_one_line_and_exit_2(argv, command, named, tmp_path, capsys):
    assert main([a.format(t=tmp_path) for a in argv]) == 2
    out, err = capsys.readouterr()
    line = one_error_line(err, f"crackvision {command}: error: ")
    assert named in line and line.endswith(f"(see crackvision {command} --help)") and out == ""
    assert "Usage:" not in err and "Try " not in err and not list(tmp_path.iterdir())


def test_usage_error_in_its_own_process_has_no_box():
    r = console(["simulate", "--out", "run", "--directions", "diagonal"])
    assert r.returncode == 2 and r.stdout == ""
    assert one_error_line(r.stderr, "crackvision simulate: error: ").count("diagonal") == 1


def test_no_command_lists_the_commands_and_exits_2(capsys):
    assert main([]) == 2
    out = capsys.readouterr().out
    assert all(c in out for c in HELP_ROWS)
