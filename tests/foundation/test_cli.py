"""The CLI: help for every command, one-line errors with exit 2, tracebacks only with --debug."""

from __future__ import annotations

import subprocess
import sys

import pytest

from photogrammetry.cli import _command_modules, build_parser, main


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "photogrammetry", *args], capture_output=True, text=True, timeout=120)


def test_top_level_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for module in _command_modules():
        assert module.NAME in out


@pytest.mark.parametrize("name", [m.NAME for m in _command_modules()])
def test_each_subcommand_help_runs_and_shows_an_example(name, capsys):
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args([name, "--help"])
    assert info.value.code == 0
    assert "Example:" in capsys.readouterr().out


def test_console_script_is_installed():
    import shutil

    exe = shutil.which("stereotrack") or str(__import__("pathlib").Path(sys.executable).with_name("stereotrack"))
    result = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and "stereotrack" in result.stdout


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().out


def test_module_entry_point_errors_are_one_line_and_debug_shows_the_traceback(tmp_path):
    quiet = run_cli("check", str(tmp_path / "missing.toml"))
    loud = run_cli("--debug", "check", str(tmp_path / "missing.toml"))
    assert quiet.returncode == 2 and "Traceback" not in quiet.stderr and len(quiet.stderr.splitlines()) == 1
    assert loud.returncode != 0 and "Traceback" in loud.stderr
