"""Compile the C written by :func:`empc.codegen.partition_to_c` or :func:`learn.to_c` and call it.

For tests, benchmarks and notebooks: the system C compiler builds a shared library of the
generated source and a small batch loop, which :mod:`ctypes` then calls on a whole array of
states at once (one call, so the timing is the C code's, not ctypes').
"""

import ctypes
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from .codegen import DTYPES
from .exceptions import CodegenError, DimensionError

__all__ = ["STRICT_FLAGS", "find_compiler", "compile_c", "CompiledLaw"]

#: The flags the generated code must pass without a warning.
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")


def find_compiler(cc=None):
    """The C compiler to use: ``cc`` if given, else ``$CC``, else the first of cc, gcc, clang
    on the ``PATH``; None if there is none."""
    for candidate in (cc, os.environ.get("CC"), "cc", "gcc", "clang"):
        if candidate and shutil.which(candidate):
            return shutil.which(candidate)
    return None


@dataclass(frozen=True, eq=False)
class CompiledLaw:
    """A generated controller compiled into a shared library.

    Attributes
    ----------
    report : CCodeReport
    library : pathlib.Path
    """

    report: object
    library: Path

    @cached_property
    def _lib(self):
        lib = ctypes.CDLL(str(self.library))
        lib[f"{self.report.name}_evaluate_batch"].restype = None
        return lib

    @property
    def table_bytes(self):
        """``<name>_table_bytes`` as the compiler counted it."""
        return ctypes.c_size_t.in_dll(self._lib, f"{self.report.name}_table_bytes").value

    def __call__(self, points):
        """``<name>_evaluate`` at each state.

        Parameters
        ----------
        points : array_like, shape (N, nx)
            Converted to the code's dtype (rounded, for float); non-finite entries are
            allowed (the C code returns -1 for them).

        Returns
        -------
        u : ndarray, shape (N, nu)
            In the code's dtype; NaN rows where it returned -1 (``u`` untouched: the rows
            start as NaN).
        index : ndarray of int, shape (N,)
            The returned value: the law index (0 for a net) or -1.
        """
        real = DTYPES[self.report.dtype]
        X = np.ascontiguousarray(points, dtype=real)
        if X.ndim != 2 or X.shape[1] != self.report.nx:
            raise DimensionError(f"points must have shape (N, {self.report.nx}), got {X.shape}")
        u = np.full((len(X), self.report.nu), np.nan, dtype=real)
        idx = np.empty(len(X), dtype=np.intc)
        fn = self._lib[f"{self.report.name}_evaluate_batch"]
        fn(ctypes.c_long(len(X)), ctypes.c_void_p(X.ctypes.data), ctypes.c_void_p(u.ctypes.data),
           ctypes.c_void_p(idx.ctypes.data))
        return u, idx.astype(np.int64)


def compile_c(report, *, cc=None, flags=STRICT_FLAGS, directory=None):
    """Build a shared library of the generated code with a batch loop over states.

    Parameters
    ----------
    report : CCodeReport
        From :func:`~empc.codegen.partition_to_c` or :func:`learn.to_c`.
    cc : str, optional
        The compiler (see :func:`find_compiler`).
    flags : sequence of str
        Compiler flags; by default the strict C99 set :data:`STRICT_FLAGS`.  Any message of
        the compiler, even a warning, fails the build.
    directory : str or os.PathLike, optional
        Where the batch loop and the library go; by default beside the source.

    Returns
    -------
    CompiledLaw

    Raises
    ------
    CodegenError
        If no compiler is found or the compilation fails (with the compiler's messages).
    """
    compiler = find_compiler(cc)
    if compiler is None:
        raise CodegenError("no C compiler found (tried $CC, cc, gcc and clang)")
    name, real, up = report.name, report.dtype, report.name.upper()
    directory = Path(directory) if directory is not None else report.source.parent
    batch = directory / f"{name}_batch.c"
    batch.write_text(f"#include \"{name}.h\"\n\n"
                     f"void {name}_evaluate_batch(long n, const {real} *x, {real} *u, int *idx);\n\n"
                     f"void {name}_evaluate_batch(long n, const {real} *x, {real} *u, int *idx)\n{{\n"
                     "    long i;\n    for (i = 0; i < n; ++i)\n"
                     f"        idx[i] = {name}_evaluate(x + i * {up}_NX, u + i * {up}_NU);\n}}\n")
    # a fresh file per build: the loader caches a library by its path
    fd, lib = tempfile.mkstemp(prefix=f"lib{name}_", suffix=".so", dir=directory)
    os.close(fd)
    cmd = [compiler, *flags, "-fPIC", "-shared", f"-I{report.header.parent}", "-o", lib,
           str(report.source), str(batch)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0 or done.stderr.strip():
        raise CodegenError(f"{' '.join(cmd)} failed:\n{done.stderr}")
    return CompiledLaw(report, Path(lib))
