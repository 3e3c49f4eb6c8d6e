"""coretray: core-located actuation for walking robots.

Stages (each a library function and a ``coretray`` subcommand):
track -> fit-damping -> simulate-tray -> fit-ps -> solve-gait -> report.
"""

from coretray_cli.cpu_kernels import pin_cpu_kernels as _pin_cpu_kernels

# before numpy loads: the same rounding on every AVX2/AVX-512 machine (see cpu_kernels)
_pin_cpu_kernels()

__version__ = "0.1.0"
