"""Every public function's parameters and every public dataclass's fields are documented.

In the style of python-control's ``docstrings_test.py``: for each module of
the package, each public function (and each public method of a public class)
defined there must have a docstring that names every one of its parameters,
and each public dataclass's docstring must name every field. A name counts as
documented when it appears as a word in the docstring (numpydoc's
``Parameters``/``Attributes`` sections, or prose).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re

import pytest
from test_layers import MODULES

SKIPPED_PARAMETERS = {"self", "cls", "args", "kwargs"}
#: Drake's LeafSystem overrides and scalar conversions keep Drake's own documented signatures.
DRAKE_OVERRIDES = re.compile(r"^(Do[A-Z]\w*|_?Calc\w*|ToScalarType\w*|ToAutoDiffXd\w*|ToSymbolic\w*)$")


def _named(doc: str, name: str) -> bool:
    return re.search(rf"(?<![\w.]){re.escape(name)}\b", doc) is not None


def _undocumented(module_name: str) -> list[str]:
    module = importlib.import_module(module_name)
    missing = []
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module_name:
            continue
        if inspect.isfunction(obj):
            missing += _function(f"{name}", obj)
        elif inspect.isclass(obj):
            doc = inspect.getdoc(obj) or ""
            if not doc:
                missing.append(f"{name}: no docstring")
            if dataclasses.is_dataclass(obj):
                missing += [
                    f"{name}.{f.name}: field undocumented"
                    for f in dataclasses.fields(obj)
                    if f.init and not f.name.startswith("_") and not _named(doc, f.name)
                ]
            for attr, member in vars(obj).items():
                if attr.startswith("_") or DRAKE_OVERRIDES.match(attr):
                    continue
                fn = member.__func__ if isinstance(member, (staticmethod, classmethod)) else member
                if inspect.isfunction(fn):
                    missing += _function(f"{name}.{attr}", fn, owner_doc=doc)
    return missing


def _function(label: str, fn, owner_doc: str = "") -> list[str]:
    doc = inspect.getdoc(fn) or ""
    if not doc:
        return [f"{label}: no docstring"]
    return [
        f"{label}: parameter {p!r} undocumented"
        for p in inspect.signature(fn).parameters
        if p not in SKIPPED_PARAMETERS and not _named(doc, p) and not _named(owner_doc, p)
    ]


@pytest.mark.parametrize("module", sorted(m for m in MODULES if not m.endswith("__main__")))
def test_public_names_are_documented(module):
    missing = _undocumented(module)
    assert not missing, f"{module}:\n" + "\n".join(missing)


def test_the_check_finds_an_undocumented_parameter():
    def shown(a: float, b: float) -> float:
        """Return a."""
        return a

    assert _function("shown", shown) == ["shown: parameter 'b' undocumented"]
