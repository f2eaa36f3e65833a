"""Untrusted ``.npz`` archives: read without unpickling or trusting a header, and checksum.

:func:`read_npz` checks every member's ``.npy`` header against the bytes the archive really
holds *before* any array is allocated, so a header that claims a 72 TiB array costs nothing,
and never unpickles (``allow_pickle=False``).  :func:`checksum` is a SHA-256 over the arrays'
names, dtypes, shapes and bytes, in name order: it detects damage and casual edits, not a
forger, who can recompute it (so the reader of a file still checks its content).
"""

import hashlib
import math
import os
import zipfile

import numpy as np

from .exceptions import FileFormatError

__all__ = ["read_npz", "write_npz", "checksum"]

#: The entry of the archive that holds the checksum of all the others.
CHECKSUM_KEY = "checksum"


def checksum(arrays):
    """SHA-256 (hex) of ``arrays`` (a dict name -> ndarray), ignoring :data:`CHECKSUM_KEY`.

    Each array enters as its name, dtype (little-endian), shape and C-order bytes, so the same
    arrays give the same digest whatever the machine or the order in memory.
    """
    digest = hashlib.sha256()
    for name in sorted(arrays):
        if name == CHECKSUM_KEY:
            continue
        arr = np.asarray(arrays[name])
        arr = np.ascontiguousarray(arr, dtype=arr.dtype.newbyteorder("<"))
        digest.update(f"{len(name)}:{name}|{arr.dtype.str}|{arr.shape}|{arr.nbytes}|".encode())
        digest.update(arr.tobytes())
    return digest.hexdigest()


def write_npz(path, arrays):
    """Write ``arrays`` (dict name -> ndarray) and their :func:`checksum` as an uncompressed npz."""
    np.savez(path, **arrays, **{CHECKSUM_KEY: np.array(checksum(arrays))})


def read_npz(path):
    """All arrays of the npz archive at ``path``, as a dict name -> ndarray.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    dict of str to ndarray

    Raises
    ------
    FileFormatError
        If the file is not a zip archive of ``.npy`` members, a member is compressed, repeated,
        holds Python objects, or its header disagrees with the bytes stored.
    OSError
        If ``path`` cannot be opened.
    """
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        try:
            with zipfile.ZipFile(fh) as zf:
                out = {}
                for info in zf.infolist():
                    name = _member_name(info, size, out)
                    out[name] = _read_member(zf, info)
                return out
        except FileFormatError:
            raise
        except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, RuntimeError, EOFError, OSError,
                ValueError) as exc:
            raise FileFormatError(f"{path} is not a readable .npz archive: {exc}") from exc


def _member_name(info, archive_size, seen):
    """The array name of a member, after checking that its stored bytes exist in the archive."""
    if not info.filename.endswith(".npy"):
        raise FileFormatError(f"archive member {info.filename!r} is not an .npy array")
    name = info.filename[: -len(".npy")]
    if name in seen:
        raise FileFormatError(f"archive member {info.filename!r} appears twice")
    # Only stored members: their size is bounded by the archive's, a compressed one's is not.
    if info.compress_type != zipfile.ZIP_STORED:
        raise FileFormatError(f"archive member {info.filename!r} is compressed; empc writes uncompressed archives")
    if info.file_size > archive_size:
        raise FileFormatError(f"archive member {info.filename!r} claims {info.file_size} bytes, "
                              f"more than the archive's {archive_size}")
    return name


def _read_member(zf, info):
    with zf.open(info) as member:
        version = np.lib.format.read_magic(member)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(member)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(member)
        else:
            raise FileFormatError(f"archive member {info.filename!r} has .npy version {version}")
        header_size = member.tell()
    if dtype.hasobject:
        raise FileFormatError(f"archive member {info.filename!r} holds Python objects, which are never unpickled")
    if not all(isinstance(n, int) and n >= 0 for n in shape):
        raise FileFormatError(f"archive member {info.filename!r} has the shape {shape}")
    claimed = header_size + math.prod(shape) * dtype.itemsize
    if claimed != info.file_size:
        raise FileFormatError(f"archive member {info.filename!r} claims shape {shape} of {dtype} "
                              f"({claimed} bytes with its header) but stores {info.file_size} bytes")
    with zf.open(info) as member:
        return np.lib.format.read_array(member, allow_pickle=False)
