"""Every public function, class and method documents each of its parameters (numpydoc).

Modelled on python-control's ``control/tests/docstrings_test.py``: for every public module of
the five packages, every public function and class defined there (and the public methods those
classes define), each parameter of the signature must appear in the numpydoc ``Parameters`` (or
``Other Parameters``) section; for a class, the parameters of its constructor may also be
documented as ``Attributes`` (a dataclass's fields are its attributes). ``*args``/``**kwargs``
count as documented when ``*args``/``**kwargs`` (or the bare name) is listed; grouped entries
(``a, b : float``) document each name. Parsing is numpydoc's ``docscrape``.

An implementation of a protocol or an override need not copy the docstring it implements:

* a method without a docstring has its base class's (Sphinx's inherited docstrings, what
  ``inspect.getdoc`` and ``autodoc_inherit_docstrings`` show);
* a docstring that opens with ``As :meth:`target``` (or ``:func:``), e.g. ``As
  :meth:`plant.Controller.initial_state`; here the integral starts at zero.``, documents the
  parameters the target's docstring documents (its own sections add to them).  The target must
  resolve (module path, then attributes), so a renamed protocol method fails here.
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


#: A docstring that documents its parameters by reference: "As :meth:`plant.Controller.step`".
_AS = re.compile(r"\s*As :(?:meth|func):`~?([\w.]+)`")


def _resolve(path: str):
    """The object a dotted ``path`` names: the longest importable module, then attributes."""
    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for part in parts[i:]:
            obj = getattr(obj, part)
        return obj
    raise ImportError(f"no module in {path!r}")


def _docstrings(func, owner: type | None = None) -> list[str]:
    """The docstrings that document ``func`` (a method of ``owner``, or a function): its own,
    that of the target it refers to with "As :meth:`...`", or, with none of its own, that of the
    same method of the first base class that has one."""
    doc = func.__doc__
    if not doc:
        for base in (owner.__mro__[1:] if owner is not None else ()):
            inherited = vars(base).get(func.__name__)
            inherited = getattr(inherited, "__func__", inherited)
            if inherited is not None and inherited.__doc__:
                return _docstrings(inherited, base)
        return []
    match = _AS.match(doc)
    if match is None:
        return [doc]
    target = _resolve(match.group(1))
    return [doc, *_docstrings(getattr(target, "__func__", target))]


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
                        yield (f"{mod.__name__}.{name}.{mname}", (func, obj),
                               ("Parameters", "Other Parameters"))


TARGETS = sorted(_targets(), key=lambda t: t[0])


@pytest.mark.parametrize(("qualname", "obj", "sections"), TARGETS, ids=[t[0] for t in TARGETS])
def test_every_parameter_is_documented(qualname, obj, sections):
    if isinstance(obj, tuple) and inspect.isfunction(obj[0]):  # a method of class obj[1]
        func, owner = obj
        params = _parameters(func)
        params_doc = set().union(*(_documented(d, sections) for d in _docstrings(func, owner)))
    elif isinstance(obj, tuple):  # a class: its constructor's parameters, in the class docstring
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


def test_implementations_refer_to_or_inherit_the_docstring_they_implement():
    """"As :meth:`...`" documents the target's parameters, an undocumented override inherits
    its base's, and a reference that does not resolve is an error, not a pass."""

    class Base:
        def step(self, x, y):
            """Step.

            Parameters
            ----------
            x, y : float
                Inputs.
            """

    class Override(Base):
        def step(self, x, y):
            pass

    class Structural:
        def yaw_samples(self, t, extra):
            """As :meth:`trajgen.yaw_references.YawReference.yaw_samples`.

            Parameters
            ----------
            extra : int
                Not in the protocol.
            """

        def broken(self, t):
            """As :meth:`trajgen.yaw_references.YawReference.no_such_method`."""

    def documented(func, owner):
        return set().union(*(_documented(d, ("Parameters",)) for d in _docstrings(func, owner)))

    assert {"x", "y"} <= documented(Override.step, Override)
    assert {"t", "extra"} <= documented(Structural.yaw_samples, Structural)
    with pytest.raises(AttributeError, match="no_such_method"):
        documented(Structural.broken, Structural)
