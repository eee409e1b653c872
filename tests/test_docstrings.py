"""Every public function, class and method documents each of its parameters (numpydoc).

Modelled on python-control's ``control/tests/docstrings_test.py``: for every public module of
the five packages, every public function and class defined there (and the public methods those
classes define), each parameter of the signature must appear in the numpydoc ``Parameters`` (or
``Other Parameters``) section; for a class, the parameters of its constructor may also be
documented as ``Attributes`` (a dataclass's fields are its attributes). ``*args``/``**kwargs``
count as documented when ``*args``/``**kwargs`` (or the bare name) is listed; grouped entries
(``a, b : float``) document each name. Parsing is numpydoc's ``docscrape``.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import warnings

import pytest
from numpydoc.docscrape import NumpyDocString

PACKAGES = ("microflight", "trajgen", "plant", "controllers", "experiments")


def _public_modules():
    for name in PACKAGES:
        pkg = importlib.import_module(name)
        yield pkg
        for info in pkgutil.walk_packages(pkg.__path__, prefix=name + "."):
            if any(part.startswith("_") for part in info.name.split(".")):
                continue
            yield importlib.import_module(info.name)


def _documented(doc: str | None, sections: tuple[str, ...]) -> set[str]:
    if not doc:
        return set()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpydoc warns on sections it does not know
        parsed = NumpyDocString(inspect.cleandoc(doc))
    names: set[str] = set()
    for section in sections:
        for param in parsed[section]:
            for part in re.split(r"\s*,\s*", param.name):
                part = part.strip()
                names.add(part)
                names.add(part.lstrip("*"))
    return names


def _parameters(func) -> list[str]:
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return []
    out = []
    for p in sig.parameters.values():
        if p.name in ("self", "cls"):
            continue
        out.append(p.name)
    return out


def _targets():
    seen: set[int] = set()
    for mod in _public_modules():
        for name, obj in vars(mod).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
                continue
            if id(obj) in seen:
                continue
            if inspect.isfunction(obj):
                seen.add(id(obj))
                yield f"{mod.__name__}.{name}", obj, ("Parameters", "Other Parameters")
            elif inspect.isclass(obj):
                seen.add(id(obj))
                init = obj.__init__ if "__init__" in vars(obj) or hasattr(
                    obj, "__dataclass_fields__") else None
                if getattr(obj, "_is_protocol", False):
                    init = None  # a typing.Protocol's __init__ is typing's (*args, **kwargs)
                if init is not None and init is not object.__init__:
                    yield (f"{mod.__name__}.{name}", (obj, init),
                           ("Parameters", "Other Parameters", "Attributes"))
                for mname, member in vars(obj).items():
                    if mname.startswith("_") and mname != "__call__":
                        continue
                    func = member
                    if isinstance(member, classmethod | staticmethod):
                        func = member.__func__
                    if inspect.isfunction(func):
                        yield (f"{mod.__name__}.{name}.{mname}", func,
                               ("Parameters", "Other Parameters"))


TARGETS = sorted(_targets(), key=lambda t: t[0])


@pytest.mark.parametrize(("qualname", "obj", "sections"), TARGETS, ids=[t[0] for t in TARGETS])
def test_every_parameter_is_documented(qualname, obj, sections):
    if isinstance(obj, tuple):  # a class: its constructor's parameters, in the class docstring
        cls, init = obj
        params = _parameters(init)
        # a subclass inherits its bases' documented fields (a dataclass's inherited fields)
        params_doc = set().union(*(_documented(c.__doc__, sections) for c in cls.__mro__
                                   if c.__module__.split(".")[0] in PACKAGES))
        if init.__doc__ and init.__doc__ != object.__init__.__doc__:
            params_doc |= _documented(init.__doc__, sections)
    else:
        params = _parameters(obj)
        params_doc = _documented(obj.__doc__, sections)
    missing = [p for p in params if p not in params_doc]
    assert not missing, f"{qualname}: parameters not in its numpydoc {sections[0]}: {missing}"


def test_the_check_finds_an_undocumented_parameter():
    """The test can fail: a function missing one parameter is caught, grouped names count."""

    def f(a, b, *args, c=1, **kwargs):
        """Do.

        Parameters
        ----------
        a, b : float
            Numbers.
        *args
            More.
        **kwargs
            Options.
        """

    documented = _documented(f.__doc__, ("Parameters",))
    assert [p for p in _parameters(f) if p not in documented] == ["c"]
    assert len(TARGETS) > 200  # the walk really reaches the packages
