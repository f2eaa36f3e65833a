"""Hostile and damaged partition files, the empty partition, and the kinds as enums (issue 16,
findings 1 and 6): a file is loaded as the partition that was saved, or refused with a
FileFormatError; never as another controller, never by unpickling or allocating what a header
claims."""

import dataclasses
import io
import pickle
import tracemalloc
import zipfile

import numpy as np
import pytest

import empc
from _helpers import rewrite_npz, set_entry
from empc import FileFormatError


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    part = empc.solve_explicit(empc.examples.double_integrator().to_mpqp())
    path = tmp_path_factory.mktemp("hostile") / "di.npz"
    part.save(path)
    return part, path


def _arrays(path):
    with np.load(path) as f:
        return {k: f[k] for k in f.files}


@pytest.mark.parametrize("version", [np.array("one"), np.array([1, 1]), np.array(1.7), np.array(True),
                                     np.array(2.0), np.array(1), np.array(99)], ids=repr)
def test_a_version_that_is_not_this_integer_is_refused(saved, tmp_path, version):
    out = rewrite_npz(saved[1], tmp_path / "v.npz", forge=True, version=version)
    with pytest.raises(FileFormatError, match="version"):
        empc.Partition.load(out)


def test_version_one_is_refused_with_a_way_out(saved, tmp_path):
    out = rewrite_npz(saved[1], tmp_path / "v.npz", forge=True, version=np.array(1))
    with pytest.raises(FileFormatError, match="solve and save again"):
        empc.Partition.load(out)


def test_a_plain_npy_file_is_refused(tmp_path):
    np.save(tmp_path / "plain.npy", np.arange(3.0))
    with pytest.raises(FileFormatError, match="not a readable .npz"):
        empc.Partition.load(tmp_path / "plain.npy")


def _with_member(path, out, name, payload, compress=zipfile.ZIP_STORED):
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(out, "w") as dst:
        for member in src.namelist():
            if member != name:
                dst.writestr(member, src.read(member))
        dst.writestr(name, payload, compress_type=compress)
    return out


@pytest.mark.parametrize("n", [10**13, 10**8])  # 72.8 TiB (as in the issue) and 800 MB of float64
def test_a_header_claiming_a_huge_array_allocates_nothing(saved, tmp_path, n):
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (n,)})
    out = _with_member(saved[1], tmp_path / "huge.npz", "Z.npy", header.getvalue() + bytes(64))
    tracemalloc.start()
    try:
        with pytest.raises(FileFormatError, match="claims shape"):
            empc.Partition.load(out)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50e6


def test_a_pickled_member_is_never_unpickled(saved, tmp_path):
    sentinel = tmp_path / "unpickled"
    evil = np.empty(1, dtype=object)
    evil[0] = _Touch(str(sentinel))
    buf = io.BytesIO()
    np.save(buf, evil, allow_pickle=True)
    out = _with_member(saved[1], tmp_path / "evil.npz", "evil.npy", buf.getvalue())
    with pytest.raises(FileFormatError, match="never unpickled"):
        empc.Partition.load(out)
    assert not sentinel.exists()


class _Touch:
    """Unpickling creates the file ``path``."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_compressed_and_repeated_members_are_refused(saved, tmp_path):
    out = tmp_path / "zipped.npz"
    np.savez_compressed(out, **_arrays(saved[1]))
    with pytest.raises(FileFormatError, match="compressed"):
        empc.Partition.load(out)
    with zipfile.ZipFile(saved[1]) as src:
        z = src.read("Z.npy")
    twice = tmp_path / "twice.npz"
    with pytest.warns(UserWarning, match="Duplicate name"):
        _with_member(saved[1], twice, "Z.npy", z)
        with zipfile.ZipFile(twice, "a") as dst:
            dst.writestr("Z.npy", z)
    with pytest.raises(FileFormatError, match="twice"):
        empc.Partition.load(twice)


def test_a_path_that_cannot_be_opened_raises_os_error(tmp_path):
    with pytest.raises(FileNotFoundError):
        empc.Partition.load(tmp_path / "nope.npz")
    with pytest.raises(OSError):
        empc.Partition.load(tmp_path)


def _swap(i, j):
    def change(a):
        a[[i, j]] = a[[j, i]]
        return a

    return change


# Each an edit that a reader must catch, with the message it gets when the checksum is forged.
EDITS = {
    "extra active_set entry": (dict(active_set=lambda a: np.r_[a, 0]), "shape"),
    "extra facet_kind entry": (dict(facet_kind=lambda a: np.r_[a, 0], facet_index=lambda a: np.r_[a, 0]), "shape"),
    "label_kind -1": (dict(label_kind=set_entry(-1, -1)), "label_kind"),
    "permuted n_rows": (dict(n_rows=lambda a: np.roll(a, 1)), "Chebyshev"),
    "two regions' laws swapped": (dict(Z=_swap(0, 1), z0=_swap(0, 1)), "solution"),
    "values swapped": (dict(r=_swap(0, 1)), "solution"),
    "unknown entry": (dict(extra=np.arange(3)), "unknown entries"),
    "missing entry": (dict(Z=None), "lacks"),
    "active index out of range": (dict(active_set=set_entry(0, 10**6)), "active_set"),
    "facet index out of range": (dict(facet_index=set_entry(0, 10**6)), "facet_index"),
    "facet kind out of range": (dict(facet_kind=set_entry(0, 5)), "facet_kind"),
    "negative count": (dict(n_rows=set_entry(0, -1)), "n_rows"),
    "float counts": (dict(n_rows=lambda a: a.astype(float)), "n_rows"),
    "NaN in a law": (dict(Z=set_entry((0, 0, 0), np.nan)), "NaN"),
    "radius zero": (dict(radius=set_entry(0, 0.0)), "radius"),
    "nu out of range": (dict(nu=np.array(0)), "nu"),
    "domain rows without a domain": (dict(has_domain=np.array(False)), "has_domain"),
    "unknown status": (dict(status=np.array("finished")), "status"),
    "stats not an object": (dict(stats=np.array("[1, 2]")), "stats"),
    "stats not JSON": (dict(stats=np.array("{")), "inconsistent"),
}


@pytest.mark.parametrize("forge", [False, True], ids=["edited", "forged"])
@pytest.mark.parametrize("edit", list(EDITS))
def test_an_edited_file_is_refused(saved, tmp_path, edit, forge):
    changes, message = EDITS[edit]
    out = rewrite_npz(saved[1], tmp_path / "edited.npz", forge=forge, **changes)
    schema = edit in ("unknown entry", "missing entry", "float counts")  # found before the checksum
    with pytest.raises(FileFormatError, match=message if forge or schema else "checksum"):
        empc.Partition.load(out)


def test_active_set_unsorted_within_a_region_is_refused(saved, tmp_path):
    part, path = saved
    i = next(i for i, r in enumerate(part.regions) if len(r.active_set) >= 2)
    start = sum(len(r.active_set) for r in part.regions[:i])
    out = rewrite_npz(path, tmp_path / "unsorted.npz",
                   active_set=_swap(start, start + 1))
    with pytest.raises(FileFormatError, match="sorted"):
        empc.Partition.load(out)


def test_a_flipped_byte_loads_the_same_partition_or_is_refused(saved, tmp_path):
    part, path = saved
    raw = path.read_bytes()
    X = np.random.default_rng(3).uniform(-6, 6, size=(500, 2))
    expected = part.evaluate(X)
    refused = 0
    for pos in np.random.default_rng(4).choice(len(raw), size=40, replace=False):
        damaged = bytearray(raw)
        damaged[pos] ^= 0xFF
        out = tmp_path / "damaged.npz"
        out.write_bytes(bytes(damaged))
        try:
            loaded = empc.Partition.load(out)
        except FileFormatError:
            refused += 1
            continue
        # Bytes zipfile ignores (times, attributes): the same arrays, hence the same controller.
        np.testing.assert_array_equal(loaded.evaluate(X), expected)
    assert refused > 20  # most bytes are array data or zip structure


# ----------------------------------------------------------------------------- empty partition
def test_an_empty_partition_evaluates_to_nan_and_round_trips(tmp_path):
    q = empc.examples.double_integrator().to_mpqp()
    part = empc.Partition((), q, empc.EnumerationStatus.TIME_LIMIT)
    X = np.zeros((3, 2))
    np.testing.assert_array_equal(part.locate(X), [-1, -1, -1])
    assert np.isnan(part.evaluate(X)).all() and part.evaluate(X).shape == (3, 1)
    assert np.isnan(part.jacobian(X)).all() and part.jacobian(X).shape == (3, 1, 2)
    assert np.isnan(part.value(X)).all() and part.value(X).shape == (3,)
    part.save(tmp_path / "empty.npz")
    loaded = empc.Partition.load(tmp_path / "empty.npz")
    assert loaded.regions == () and loaded.status is empc.EnumerationStatus.TIME_LIMIT
    assert loaded.feasible_set is None and loaded.mpqp.labels == q.labels
    np.testing.assert_array_equal(loaded.mpqp.S, q.S)
    assert np.isnan(loaded.evaluate(X)).all()


# ----------------------------------------------------------------------------- kinds as enums
def test_kinds_are_enums_that_still_compare_to_their_strings(saved):
    part, _ = saved
    sources = [s for r in part.regions for srcs in r.facet_sources for s in srcs]
    assert all(type(s.kind) is empc.FacetKind for s in sources)
    assert all(type(lab.kind) is empc.LabelKind for lab in part.mpqp.labels)
    # str-valued on purpose: code comparing with the documented strings keeps its meaning.
    assert part.mpqp.labels[0].kind == "input" and part.mpqp.labels[-1].kind == empc.LabelKind.STATE
    assert {s.kind for s in sources} >= {"primal", "dual"}


def test_mpqp_labels_take_kinds_or_their_values_and_refuse_others():
    q = empc.examples.double_integrator().to_mpqp()
    args = (q.H, q.F, q.G, q.w, q.S)
    m = len(q.w)
    given = empc.MPQP(*args, labels=[("state", 1, i) for i in range(m)])
    assert all(lab.kind is empc.LabelKind.STATE for lab in given.labels)
    with pytest.raises(empc.InvalidValueError, match="kind must be one of"):
        empc.MPQP(*args, labels=[("stat", 1, i) for i in range(m)])
    with pytest.raises(empc.DimensionError, match=r"\(kind, step, row\)"):
        empc.MPQP(*args, labels=[("state", 1)] * m)


def test_the_file_layout_covers_every_region_field_and_kind():
    from empc import io

    assert set(io.REGION_LAYOUT) == {f.name for f in dataclasses.fields(empc.Region)}
    assert set(io._FACET_KINDS) == set(empc.FacetKind) and len(io._FACET_KINDS) == len(empc.FacetKind)
    assert set(io._LABEL_KINDS) == set(empc.LabelKind) and len(io._LABEL_KINDS) == len(empc.LabelKind)


def test_facet_sources_pickle_with_their_kind():
    # Regions travel to worker processes by pickle.
    src = empc.FacetSource(empc.FacetKind.DUAL, 3)
    assert pickle.loads(pickle.dumps(src)) == src and pickle.loads(pickle.dumps(src)).kind is empc.FacetKind.DUAL


def test_a_sliver_whose_value_function_cancels_round_trips(tmp_path):
    # random_mpc(8, nx=6, N=2) has a sliver whose law has |Z| = 9e4: the stored value
    # function's three terms are 7e12 at its centre for a value of 1.5e3, and their rounding
    # (2e-3) failed the load's check, which scaled the tolerance by the QP's terms only
    part = empc.solve_explicit(empc.examples.random_mpc(8, nx=6, N=2).to_mpqp())
    path = tmp_path / "r8.npz"
    part.save(path)
    loaded = empc.io.load_partition(path)
    assert len(loaded.regions) == len(part.regions)
    X = np.array([r.interior_point for r in part.regions])
    np.testing.assert_array_equal(loaded.evaluate(X, method="scan"), part.evaluate(X, method="scan"))
