"""Every public function is documented, with its parameters, and every command option has help."""

import importlib
import inspect
import pkgutil
import re

import typer.main

import coretray_cli
from coretray_cli.cli import COMMANDS, app

#: Packages left out of the parameter check (none at present).
PARAMETER_CHECK_EXCLUDES = ()


def _modules():
    for info in pkgutil.walk_packages(coretray_cli.__path__, "coretray_cli."):
        if info.name.endswith("__main__"):
            continue
        yield importlib.import_module(info.name)


def _public(mod):
    """Public functions and classes defined in ``mod``."""
    for name, obj in vars(mod).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
            continue
        if inspect.isfunction(obj) or inspect.isclass(obj):
            yield name, obj


def _callables(mod):
    """(qualified name, function, docstrings that may document its parameters) of the
    public functions of ``mod`` and the public methods of its public classes; a
    constructor's parameters may be documented in the class docstring."""
    for name, obj in _public(mod):
        if inspect.isfunction(obj):
            yield f"{mod.__name__}.{name}", obj, [obj.__doc__]
            continue
        for attr, member in vars(obj).items():
            fn = member.__func__ if isinstance(member, (staticmethod, classmethod)) else member
            if not inspect.isfunction(fn) or fn.__code__.co_filename == "<string>":
                continue   # not a function, or generated (a dataclass's __init__)
            if attr == "__init__":
                yield f"{mod.__name__}.{name}", fn, [obj.__doc__, fn.__doc__]
            elif not attr.startswith("_"):
                yield f"{mod.__name__}.{name}.{attr}", fn, [fn.__doc__]


def _parameters(fn):
    for p in list(inspect.signature(fn).parameters.values()):
        if p.name in ("self", "cls") or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        yield p.name


def test_public_functions_and_classes_have_docstrings():
    missing = []
    for mod in _modules():
        for name, obj in _public(mod):
            if not (obj.__doc__ and obj.__doc__.strip()):
                missing.append(f"{mod.__name__}.{name}")
    assert not missing, "undocumented: " + ", ".join(missing)


def test_public_functions_document_their_parameters():
    """Each parameter of a public function or method is named in its docstring (numpy
    style ``name : ...`` or in the text, e.g. ``theta0`` (rad)); the command functions
    are covered by their options' help instead."""
    missing = []
    for mod in _modules():
        if mod.__name__.startswith(PARAMETER_CHECK_EXCLUDES + ("coretray_cli.commands",)):
            continue
        for qualname, fn, docs in _callables(mod):
            text = " ".join(d for d in docs if d)
            if not text:
                continue   # reported by the docstring test
            for param in _parameters(fn):
                if not re.search(rf"(?<![\w.]){re.escape(param)}(?!\w)", text):
                    missing.append(f"{qualname}({param})")
    assert not missing, "parameters not in the docstring: " + ", ".join(missing)


def test_every_command_option_has_help():
    group = typer.main.get_command(app)
    ctx = group.make_context("coretray", ["--help"], resilient_parsing=True)
    assert group.list_commands(ctx) == list(COMMANDS)
    missing = []
    for name in group.list_commands(ctx):
        command = group.get_command(ctx, name)
        assert command is not None and command.name == name
        assert command.help, f"command {name} has no help"
        for param in command.params:
            if param.name == "help":
                continue
            if not getattr(param, "help", None):
                missing.append(f"{name} {param.opts[0] if param.opts else param.name}")
    assert not missing, "options without help: " + ", ".join(missing)
