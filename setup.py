"""The compiled kernels: each ``_*.pyx`` beside the module it serves, built by Cython and
the system's C compiler when the package is built or installed (docs/compiled.md)."""

import os
import sys
from pathlib import Path

from Cython.Build import cythonize
from setuptools import Extension, setup

# -O3 lets the compiler vectorise the kernels' inner loops, and so does -fno-math-errno
# (a square root that need not set errno is one instruction, in a loop too; no result
# changes). Contraction of a multiply and an add into one fused instruction is off: it
# rounds once where NumPy rounds twice, and the kernels give NumPy's bits (GCC contracts
# by default wherever the target has FMA).
# -fno-trapping-math lets a loop compute both sides of a choice between floats and then
# pick one (a select: the loop vectorises); no value changes, only the
# floating-point exception flags, which nothing reads.
FLAGS = [] if sys.platform == "win32" else ["-O3", "-fno-math-errno", "-fno-trapping-math",
                                            "-ffp-contract=off"]

DIRECTIVES = {
    "language_level": 3,
    # The kernels index within the shapes they are given and never from the end; C's
    # division (inf and NaN for floats, as NumPy's) without a check per division.
    "boundscheck": False,
    "wraparound": False,
    "initializedcheck": False,
    "cdivision": True,
}

SOURCES = sorted(Path("src").glob("skelgrasp/**/_*.pyx"))
# Declarations the kernels share (cimported, ``_*.pxd``): a kernel is rebuilt when one
# changes.
SHARED = [str(path) for path in sorted(Path("src").glob("skelgrasp/**/_*.pxd"))]

# The C files compile one per core (build_ext's own parallel option): an install compiles
# some thirty kernels.
setup(ext_modules=cythonize(
    [Extension(".".join(path.relative_to("src").with_suffix("").parts), [str(path)],
               depends=SHARED, extra_compile_args=FLAGS) for path in SOURCES],
    compiler_directives=DIRECTIVES, nthreads=os.cpu_count() or 1),
      options={"build_ext": {"parallel": os.cpu_count() or 1}})
