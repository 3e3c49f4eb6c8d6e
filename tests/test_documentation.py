"""Every public function is documented, and every command option has help text."""

import importlib
import inspect
import pkgutil

import typer.main

import coretray_cli
from coretray_cli.cli import app


def _modules():
    for info in pkgutil.walk_packages(coretray_cli.__path__, "coretray_cli."):
        if info.name.endswith("__main__"):
            continue
        yield importlib.import_module(info.name)


def test_public_functions_and_classes_have_docstrings():
    missing = []
    for mod in _modules():
        for name, obj in vars(mod).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
                continue
            if inspect.isfunction(obj) or inspect.isclass(obj):
                if not (obj.__doc__ and obj.__doc__.strip()):
                    missing.append(f"{mod.__name__}.{name}")
    assert not missing, "undocumented: " + ", ".join(missing)


def test_every_command_option_has_help():
    group = typer.main.get_command(app)
    missing = []
    for name, command in group.commands.items():
        assert command.help, f"command {name} has no help"
        for param in command.params:
            if param.name == "help":
                continue
            if not getattr(param, "help", None):
                missing.append(f"{name} {param.opts[0] if param.opts else param.name}")
    assert not missing, "options without help: " + ", ".join(missing)
