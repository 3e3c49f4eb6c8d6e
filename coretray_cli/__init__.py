"""coretray: core-located actuation for walking robots.

Stages (each a library function and a ``coretray`` subcommand):
track -> fit-damping -> simulate-tray -> fit-ps -> solve-gait -> report.
"""

__version__ = "0.1.0"
