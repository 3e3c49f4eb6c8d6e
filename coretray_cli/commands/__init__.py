"""One module per subcommand; each exposes ``register(app)``.

Command functions only parse options, call the stage's library function and
write its result through :mod:`coretray_cli.io.artifacts`.
"""
