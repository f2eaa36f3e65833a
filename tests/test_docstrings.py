"""Every public name is documented (numpydoc), and what its docstring documents is what it takes.

The docstrings are read with numpydoc's own parser (:class:`numpydoc.docscrape.NumpyDocString`),
so a section that Sphinx would render wrongly, or a parameter missing, misnamed or out of
order, fails here.
"""

import enum
import inspect

import pytest
from numpydoc.docscrape import NumpyDocString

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


def signature_names(obj):
    """The parameters of ``obj`` as numpydoc writes them (``*args``, ``**kwargs``), or None.

    ``self``, ``cls`` and private (``_``-prefixed) parameters are left out; None when Python
    cannot give a signature (builtins, exceptions).
    """
    try:
        params = inspect.signature(obj).parameters.values()
    except (TypeError, ValueError):
        return None
    stars = {inspect.Parameter.VAR_POSITIONAL: "*", inspect.Parameter.VAR_KEYWORD: "**"}
    return [stars.get(p.kind, "") + p.name for p in params
            if p.name not in ("self", "cls") and not p.name.startswith("_")]


def section_names(doc, section):
    """The names a numpydoc section documents, in order (``x, y : float`` gives two)."""
    return [n.strip() for entry in doc[section] for n in entry.name.split(",")]


OBJECTS = list(public_objects())


@pytest.mark.parametrize("qualname,obj", OBJECTS, ids=[q for q, _ in OBJECTS])
def test_documented(qualname, obj):
    text = inspect.getdoc(obj)
    assert text and text.strip().splitlines()[0].strip(), f"{qualname} has no docstring"
    doc = NumpyDocString(text)
    assert doc["Summary"], f"{qualname}: numpydoc finds no summary line"
    names = signature_names(obj)
    if names is None or (inspect.isclass(obj) and issubclass(obj, (enum.Enum, BaseException))):
        return  # Enum's and Exception's signatures are their base classes', not the API
    params = section_names(doc, "Parameters")
    if params:
        assert params == names, f"{qualname}: Parameters documents {params}, the signature is {names}"
    elif inspect.isclass(obj):
        # a value type documents its fields as Attributes (which may also list properties)
        missing = [n for n in names if n not in section_names(doc, "Attributes")]
        assert not missing, f"{qualname}: {missing} neither in Parameters nor in Attributes"
    elif names and not qualname.split(".")[-1].startswith("from_"):
        # a one-line docstring may name its arguments in the line; a longer one needs the section
        assert len(text.strip().splitlines()) == 1, f"{qualname}: no Parameters section for {names}"
