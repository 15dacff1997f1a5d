"""Build the native library loaded by ctypes: the C99 runtime (runtime/src) and the
simulation kernels (src/strongarm/sim/_kernel.c, one sample at a time, and _lanes.c, several per pass), as one shared object
``strongarm/_native*.so``.  It is a plain C library (no Python C API); strongarm
locates and loads it with ctypes (strongarm/native.py)."""

from glob import glob

from setuptools import Extension, setup

native = Extension(
    "strongarm._native",
    sources=sorted(glob("runtime/src/*.c")) + ["src/strongarm/sim/_kernel.c", "src/strongarm/sim/_lanes.c"],
    include_dirs=["runtime/include", "runtime/src", "src/strongarm/sim"],
    depends=["src/strongarm/sim/_kernel.h"],
    define_macros=[("SA_BUILD_SHARED", "1")],
    extra_compile_args=["-std=c99", "-O2", "-ffp-contract=off", "-fno-strict-aliasing", "-fno-wrapv", "-Wno-psabi"],
    # -fno-wrapv: Python's own CFLAGS carry -fwrapv, under which GCC could not treat a lane index
    # (int arithmetic) as contiguous; the kernels rely on no signed overflow
    libraries=["m"],
    py_limited_api=False,
)

setup(ext_modules=[native])
