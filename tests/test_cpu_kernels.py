"""coretray_cli.cpu_kernels: OpenBLAS and numpy asked for their AVX2 kernels before they load."""

from __future__ import annotations

import os
import subprocess
import sys

from coretray_cli.cpu_kernels import NUMPY_DISABLED, OPENBLAS_CORE, cpu_flags, pin_cpu_kernels

AVX2 = frozenset({"sse2", "avx", "avx2", "fma"})


def test_pins_both_on_an_avx2_fma_cpu():
    env = {}
    assert pin_cpu_kernels(env, AVX2 | {"avx512f"}) == env
    assert env == {"OPENBLAS_CORETYPE": OPENBLAS_CORE, "NPY_DISABLE_CPU_FEATURES": NUMPY_DISABLED}


def test_leaves_other_cpus_user_settings_and_the_opt_out_alone():
    assert pin_cpu_kernels(env := {}, frozenset({"sse2", "avx"})) == {} and env == {}
    env = {"OPENBLAS_CORETYPE": "Sandybridge"}
    assert pin_cpu_kernels(env, AVX2) == {} and env == {"OPENBLAS_CORETYPE": "Sandybridge"}
    env = {"CORETRAY_NATIVE_KERNELS": "1"}
    assert pin_cpu_kernels(env, AVX2) == {} and set(env) == {"CORETRAY_NATIVE_KERNELS"}


def test_cpu_flags_read_from_cpuinfo(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nflags\t\t: fpu sse2 avx2 fma\n\nprocessor\t: 1\nflags\t: fpu\n")
    assert cpu_flags(str(info)) == {"fpu", "sse2", "avx2", "fma"}
    assert cpu_flags(str(tmp_path / "none")) == frozenset()


def test_the_command_pins_them_before_numpy_loads():
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES", "CORETRAY_NATIVE_KERNELS")}
    code = ("import sys, os, coretray_cli; loaded = 'numpy' in sys.modules; "
            "print(loaded, os.environ.get('OPENBLAS_CORETYPE'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True).stdout.split()
    assert out[0] == "False"
    if {"avx2", "fma"} <= cpu_flags():
        assert out[1] == OPENBLAS_CORE
