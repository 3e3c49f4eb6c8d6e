"""The command line answers at once: its import and a command's help load no stage library."""

import json
import subprocess
import sys

import pytest

from coretray_cli.cli import COMMANDS

#: What the command line must not load before a command runs: casadi, OpenCV,
#: matplotlib and scipy.stats together took 2.6 s of the 3.8 s `coretray --help`.
HEAVY = {"casadi", "cv2", "matplotlib", "scipy.stats", "scipy", "numpy", "h5py", "pydantic", "numba"}
#: Every command's help: its module imports its stage's libraries only when it runs.
LIGHT = list(COMMANDS)


def _modules_after(code: str) -> set[str]:
    """The modules a fresh interpreter has loaded after running ``code``."""
    out = subprocess.run([sys.executable, "-c", code + "\nimport json, sys\n"
                          "print(json.dumps(sorted(sys.modules)))"],
                         capture_output=True, text=True, check=True)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def test_importing_the_cli_loads_no_stage_library():
    loaded = _modules_after("import coretray_cli.cli")
    assert not HEAVY & loaded
    assert not {module for module, _ in COMMANDS.values()} & loaded


def test_the_listing_imports_no_command():
    loaded = _modules_after("from coretray_cli.cli import main\n"
                            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass")
    assert not HEAVY & loaded
    assert not {module for module, _ in COMMANDS.values()} & loaded


@pytest.mark.parametrize("command", LIGHT)
def test_a_command_help_loads_only_that_command(command):
    loaded = _modules_after("from coretray_cli.cli import main\n"
                            f"try:\n    main([{command!r}, '--help'])\nexcept SystemExit:\n    pass")
    assert not HEAVY & loaded
    others = {module for module, _ in COMMANDS.values()} - {COMMANDS[command][0]}
    assert COMMANDS[command][0] in loaded and not others & loaded


def test_every_listed_command_is_registered_under_its_name():
    from coretray_cli.cli import load_command

    for name, (module, summary) in COMMANDS.items():
        assert module.startswith("coretray_cli.commands.") and summary.strip()
        command = load_command(name)
        assert command.name == name and command.help


def test_a_mistyped_command_names_the_nearest():
    out = subprocess.run([sys.executable, "-m", "coretray_cli", "simulate-try"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "Did you mean 'simulate-tray'?" in out.stderr
