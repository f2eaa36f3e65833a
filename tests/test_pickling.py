"""Pickled copies (as sent to other processes) keep the read-only arrays read-only."""

import pickle

import numpy as np
import pytest

import empc
import learn
from empc._validation import KeepsArraysReadOnly


def _arrays(obj, path="obj", seen=None):
    """(path, array) for every array held by ``obj`` and the library objects inside it."""
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        yield path, obj
    elif isinstance(obj, KeepsArraysReadOnly):
        for name, value in vars(obj).items():
            yield from _arrays(value, f"{path}.{name}", seen)
    elif isinstance(obj, (tuple, list)):
        for i, value in enumerate(obj):
            yield from _arrays(value, f"{path}[{i}]", seen)


@pytest.fixture(scope="module")
def objects(di_partition):
    mpc, part = di_partition
    C = empc.max_control_invariant_set(mpc.A, mpc.B, mpc.X, mpc.U)
    X = empc.hit_and_run(C, 20, rng=np.random.default_rng(0), thin=5)
    data = learn.label_by_lookup(part, X)
    nets = learn.train_ensemble([data], 1.0, [0], learn.TrainConfig(hidden=(4,), max_epochs=2))
    regions = learn.linear_regions(nets.net(0), C)
    part.locate(X)  # caches lookup structures inside the partition
    traj = empc.simulate.simulate(mpc.A, mpc.B, part.evaluate, X[:3], 2)
    return dict(polytope=C, mpc=mpc, mpqp=mpc.mpqp, partition=part, region=part.regions[0], dataset=data,
                net_regions=regions, activation_region=regions.regions[0], nets=nets, trajectories=traj,
                comparison=learn.compare_with_partition(regions, part), tree=part.locator("tree"),
                stacked=part.locator("scan"))


NAMES = ["polytope", "mpc", "mpqp", "partition", "region", "dataset", "net_regions", "activation_region", "nets",
         "trajectories", "comparison", "tree", "stacked"]


@pytest.mark.parametrize("name", NAMES)
def test_every_array_is_read_only(objects, name):
    """DESIGN.md rule 3: value types hold read-only arrays (private caches aside)."""
    arrays = dict(_arrays(objects[name]))
    writable = [path for path, a in arrays.items() if a.flags.writeable and "._" not in path]
    assert arrays and not writable


@pytest.mark.parametrize("name", NAMES)
def test_pickled_copy_keeps_flags_and_values(objects, name):
    obj = objects[name]
    before = dict(_arrays(obj))
    after = dict(_arrays(pickle.loads(pickle.dumps(obj))))
    assert before.keys() == after.keys() and before
    read_only = [path for path, a in before.items() if not a.flags.writeable]
    assert read_only, "the object should hold read-only arrays"
    for path, a in before.items():
        assert after[path].flags.writeable == a.flags.writeable, path
        np.testing.assert_array_equal(after[path], a)


def test_fields_said_to_hold_no_arrays_hold_none(objects):
    # pickling skips searching them for read-only arrays (empc._validation.KeepsArraysReadOnly)
    from empc._validation import _read_only_paths

    for region in objects["partition"].regions:
        for name in type(region)._FIELDS_WITHOUT_ARRAYS:
            value = getattr(region, name)
            assert not _read_only_paths(value)
            assert all(not isinstance(x, np.ndarray) for item in value
                       for x in (item if isinstance(item, tuple) else (item,)))


def test_a_trusted_region_is_the_region_of_its_fields(objects):
    # the enumerator builds regions with Region.trusted (no checks): it still needs every field
    region = objects["region"]
    fields = {name: getattr(region, name) for name in type(region).__dataclass_fields__}
    copy = empc.Region.trusted(**fields)
    assert all(getattr(copy, name) is value for name, value in fields.items())
    np.testing.assert_array_equal(copy.K, region.K)
    del fields["radius"]
    with pytest.raises(TypeError, match="radius"):
        empc.Region.trusted(**fields)
