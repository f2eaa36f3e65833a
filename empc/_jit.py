"""numba's on-disk cache for kernels that call the kernels of other modules.

numba invalidates a cached function when its own source file changes (its modification time
and size), not when a function it calls from another module does: the caller's machine code,
which holds its callee's, would then run stale.  The modules of one call chain
(:data:`CHAIN`) are therefore invalidated together: a hash of their sources is kept beside
numba's cache files, and where it has changed every cache file of the chain is removed, at
import, before any of them is loaded.  Every kernel of the chain is decorated with
:data:`kernel`.
"""

import hashlib
import pathlib

import numba

#: The modules whose kernels call each other: a change to any recompiles all.
CHAIN = ("_linalg", "_feasibility", "_candidate", "_critical_region", "_vertices", "_facets", "_supports")
#: The hash of the chain's sources, in the cache directory.
STAMP = "kernel-chain.sha256"


def refresh_chain_cache(source_dir, modules, cache_dirs):
    """Remove the numba cache files of ``modules`` (names of ``.py`` files in ``source_dir``)
    from ``cache_dirs`` if their sources' hash differs from the one stamped in the first of
    them, and stamp the new one.  Returns whether files were removed.  A directory that cannot
    be written (a read-only install, whose sources do not change) is left as it is."""
    source_dir = pathlib.Path(source_dir)
    digest = hashlib.sha256(b"".join((source_dir / f"{m}.py").read_bytes() for m in modules)).hexdigest()
    stamp = pathlib.Path(cache_dirs[0]) / STAMP
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        for directory in map(pathlib.Path, cache_dirs):
            for name in modules:
                for path in directory.glob(f"{name}.*.nb[ic]"):
                    path.unlink(missing_ok=True)  # another process may have removed it
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        return False
    return True


def _cache_dirs():
    """Where numba keeps the cache files of this package's modules: ``__pycache__`` beside
    them, and below ``NUMBA_CACHE_DIR`` where that is set (numba's layout, searched)."""
    here = pathlib.Path(__file__).parent
    dirs = [here / "__pycache__"]
    if numba.config.CACHE_DIR:
        root = pathlib.Path(numba.config.CACHE_DIR)
        dirs += sorted({path.parent for path in root.rglob("_candidate.*.nbi") if "empc" in str(path)})
    return dirs


refresh_chain_cache(pathlib.Path(__file__).parent, CHAIN, _cache_dirs())

#: The decorator of the chain's kernels: compiled, cached on disk.
kernel = numba.njit(cache=True)
