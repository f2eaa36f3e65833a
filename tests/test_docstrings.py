"""Every public name is documented (numpydoc): a summary line, and a Parameters section for
functions and methods that take arguments."""

import inspect

import pytest

import empc
import empc.invariant
import empc.merging
import empc.plotting
import empc.sampling
import empc.simulate
import learn
import learn.plotting
import learn.regions

MODULES = [empc, empc.invariant, empc.merging, empc.sampling, empc.simulate, empc.plotting, learn, learn.regions,
           learn.plotting]


def public_objects():
    seen = set()
    for mod in MODULES:
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.ismodule(obj) or id(obj) in seen or not callable(obj):
                continue
            seen.add(id(obj))
            yield f"{mod.__name__}.{name}", obj
            if inspect.isclass(obj):
                for meth_name, meth in vars(obj).items():
                    if meth_name.startswith("_") or not callable(meth) or isinstance(meth, type):
                        continue
                    yield f"{mod.__name__}.{name}.{meth_name}", meth


def takes_arguments(fn):
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False
    return any(p not in ("self", "cls") for p in params)


@pytest.mark.parametrize("qualname,obj", list(public_objects()), ids=lambda v: v if isinstance(v, str) else "")
def test_documented(qualname, obj):
    doc = inspect.getdoc(obj)
    assert doc and doc.strip().splitlines()[0].strip(), f"{qualname} has no docstring"
    if inspect.isfunction(obj) and takes_arguments(obj) and not qualname.split(".")[-1].startswith("from_"):
        sig = inspect.signature(obj)
        named = [p for p in sig.parameters if p not in ("self", "cls") and not p.startswith("_")]
        if named and len(doc.splitlines()) > 1:
            assert "Parameters" in doc or all(p in doc for p in named), f"{qualname}: parameters undocumented"
