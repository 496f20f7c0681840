"""Every public name is documented: what the documentation site (docs/, built in CI) shows of it exists.

The site's API reference is generated from the ``__all__`` of each namespace; Sphinx then fails on a public
method without a docstring, a docstring that does not parse or a broken cross-reference. This test checks,
without Sphinx, the names the site is built from: each listed name exists and every public function, class
and module among them has a docstring, and each example script has one (the gallery shows it).
"""
import ast
import importlib
import inspect
import pathlib

import pytest

NAMESPACES = ["pyjam", "pyjam.ensemble", "pyjam.measure", "pyjam.space", "pyjam.shapes"]
EXAMPLES = pathlib.Path(__file__).resolve().parent.parent / "examples"


def _public(ns):
    mod = importlib.import_module(ns)
    assert isinstance(mod.__all__, list) and mod.__all__, f"{ns}.__all__ is empty"
    assert len(set(mod.__all__)) == len(mod.__all__), f"{ns}.__all__ lists a name twice"
    return mod, mod.__all__


@pytest.mark.parametrize("ns", NAMESPACES)
def test_every_public_name_exists_and_has_a_docstring(ns):
    mod, names = _public(ns)
    assert (mod.__doc__ or "").strip(), f"module {ns} has no docstring"
    missing = [n for n in names if not hasattr(mod, n)]
    assert not missing, f"{ns}.__all__ names what {ns} does not define: {missing}"
    undocumented = []
    for n in names:
        obj = getattr(mod, n)
        if inspect.ismodule(obj) or inspect.isclass(obj) or inspect.isroutine(obj):
            if not (inspect.getdoc(obj) or "").strip():
                undocumented.append(n)
    assert not undocumented, f"public names of {ns} without a docstring: {undocumented}"


@pytest.mark.parametrize("ns", NAMESPACES)
def test_public_classes_document_their_public_methods(ns):
    mod, names = _public(ns)
    undocumented = []
    for n in names:
        cls = getattr(mod, n)
        if not inspect.isclass(cls) or not cls.__module__.startswith("pyjam"):
            continue
        for attr, member in vars(cls).items():
            if attr.startswith("_"):
                continue
            func = member.fget if isinstance(member, property) else getattr(member, "__func__", member)
            if inspect.isfunction(func) and not (func.__doc__ or "").strip():
                undocumented.append(f"{n}.{attr}")
    assert not undocumented, f"public methods of {ns} without a docstring: {undocumented}"


@pytest.mark.skipif(not EXAMPLES.is_dir(), reason="examples/ is not next to the tests")
def test_every_example_script_has_a_docstring():
    scripts = sorted(EXAMPLES.glob("*.py"))
    assert scripts
    bare = [p.name for p in scripts if not ast.get_docstring(ast.parse(p.read_text(encoding="utf-8")))]
    assert not bare, f"example scripts without a docstring (the gallery shows it): {bare}"
