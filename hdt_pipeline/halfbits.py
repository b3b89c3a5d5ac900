"""Half floats inside numba kernels: their uint16 bit patterns and LLVM's conversions.

numba's CPU target takes no float16 arrays, so half values travel as their
uint16 bit patterns (``a.view(np.uint16)``); the intrinsics below convert a
bit pattern to float32 (exact) and a float32 to the nearest half (round to
nearest even, overflow to inf). LLVM lowers them to the CPU's conversion
instructions (F16C on x86-64, native on arm64) and vectorises loops over them;
:data:`HALF_NATIVE` says whether this CPU has them (without, LLVM would call a
runtime routine numba does not link: use float32 arrays instead).
"""

from __future__ import annotations

import platform

import llvmlite.binding as llvm
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic


def _native_half() -> bool:
    machine = platform.machine().lower()
    if machine in ("aarch64", "arm64"):
        return True
    return machine in ("x86_64", "amd64") and bool(llvm.get_host_cpu_features().get("f16c"))


#: True when the CPU converts half floats in hardware.
HALF_NATIVE = _native_half()


def _fpext(context, builder, signature, args):
    return builder.fpext(builder.bitcast(args[0], ir.HalfType()), ir.FloatType())


@intrinsic
def half_to_float(typingctx, bits):
    """uint16 bits of a half -> float32 (exact)."""
    return types.float32(types.uint16), _fpext


@intrinsic
def float_to_half(typingctx, value):
    """float32 -> uint16 bits of the nearest half (ties to even; beyond the range: inf)."""

    def codegen(context, builder, signature, args):
        return builder.bitcast(builder.fptrunc(args[0], ir.HalfType()), ir.IntType(16))

    return types.uint16(types.float32), codegen


@intrinsic
def as_float32(typingctx, value):
    """A texel value as float32: a float32 as it is, a uint16 as the bits of a half.

    Lets one kernel read both a float32 array and a float16 array passed as its
    bits (:func:`kernel_view`); numba compiles it once per array type.
    """
    if value == types.float32:
        return types.float32(types.float32), lambda context, builder, signature, args: args[0]
    if value == types.uint16:
        return types.float32(types.uint16), _fpext
    return None


def texel_dtype(stored: str) -> np.dtype:
    """The dtype to hold texels stored as ``stored`` ("float16" / "float32") in memory
    for the kernels: float16 as it is when this CPU converts halves in hardware
    (half the memory, exact), else float32."""
    return np.dtype(np.float16 if stored == "float16" and HALF_NATIVE else np.float32)


def kernel_view(a: np.ndarray) -> np.ndarray:
    """What a kernel taking :func:`as_float32` values reads: a float16 array as its
    uint16 bits (a view, no copy), any other array as it is."""
    return a.view(np.uint16) if a.dtype == np.float16 else a
