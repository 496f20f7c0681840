"""Sphinx extension of pyjam's documentation: pages generated from the code at build time.

* ``api/<namespace>.rst`` for ``pyjam``, its submodules listed in ``pyjam.__all__``, and ``pyjam.ensemble``:
  a summary table of every name in the namespace's ``__all__`` and the full entry of each object. An object
  exported by several namespaces (``pyjam.Box`` is ``pyjam.space.Box``) is described once, on the first
  page that exports it; the other tables and every cross-reference to another of its names
  (``pyjam.results.JamResult``, ``pyjam.packing.Packing.stress``) resolve to that entry.
* ``scripts/<name>.rst`` for every ``examples/*.py``: its docstring and source. The gallery page
  (``gallery.md``, written by hand: the pictures, commands and the paper's claims) must link every one of
  them; a script it does not link is a build warning (so an error under ``-W``).
* ``getting_started.ipynb``: a copy of ``examples/getting_started.ipynb`` (executed by myst-nb).

A public constant without a ``#:`` comment where it is defined, or a public function or class without a
docstring, is a build warning. The generated files are not tracked (``docs/.gitignore``).
"""
from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import os
import re
import shutil

from sphinx.util import logging

logger = logging.getLogger(__name__)

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))      # docs/
ROOT = os.path.dirname(HERE)
EXAMPLES = os.path.join(ROOT, "examples")
NOTEBOOK = "getting_started.ipynb"

#: Namespaces with an API page, in the order that decides where a shared object is described.
TOP = "pyjam"
EXTRA_NAMESPACES = ["pyjam.ensemble"]

_KINDS = (("module", "Submodules"), ("class", "Classes"), ("function", "Functions"), ("data", "Constants"))


def namespaces() -> list[str]:
    """The public namespaces: ``pyjam``, its submodules listed in ``pyjam.__all__``, ``pyjam.ensemble``."""
    top = importlib.import_module(TOP)
    subs = [f"{TOP}.{n}" for n in top.__all__ if inspect.ismodule(getattr(top, n))]
    return [TOP] + subs + [m for m in EXTRA_NAMESPACES if m not in subs]


def modules() -> list[str]:
    """Every other module of the package (not private, not ``__main__`` or ``cli``): one page each."""
    primary = set(namespaces())
    return [m for m in _pyjam_modules() if m not in primary
            and not any(part.startswith("_") for part in m.split(".")) and m != f"{TOP}.cli"]


def _kind(obj) -> str:
    if inspect.ismodule(obj):
        return "module"
    if inspect.isclass(obj):
        return "class"
    if callable(obj):
        return "function"
    return "data"


def _constant_doc(module_name: str, name: str) -> str | None:
    """The ``#:`` comment above ``name = ...`` in the module that defines it (or in any pyjam module)."""
    candidates = [module_name] + [m for m in _pyjam_modules() if m != module_name]
    for mod in candidates:
        path = getattr(importlib.import_module(mod), "__file__", None)
        if not path or not path.endswith(".py"):
            continue
        lines = open(path, encoding="utf-8").read().splitlines()
        for i, line in enumerate(lines):
            m = re.match(r"([A-Za-z_][\w, ]*?)\s*(:[^=]*)?=(?!=)", line)
            if m and name in [t.strip() for t in m[1].split(",")]:
                j = i
                while j > 0 and lines[j - 1].lstrip().startswith("#:"):
                    j -= 1
                if j < i:
                    return " ".join(ln.lstrip()[2:].strip() for ln in lines[j:i])
    return None


def _pyjam_modules() -> list[str]:
    pkg = importlib.import_module(TOP)
    base = os.path.dirname(pkg.__file__)
    out = []
    for dirpath, _, files in os.walk(base):
        for f in sorted(files):
            if f.endswith(".py") and f != "__main__.py":
                rel = os.path.relpath(os.path.join(dirpath, f), base)[:-3].replace(os.sep, ".")
                out.append(TOP if rel == "__init__" else f"{TOP}.{rel.removesuffix('.__init__')}")
    return out


def build_inventory() -> tuple[dict[str, list[tuple[str, str]]], dict[int, str]]:
    """Per namespace, its (name, kind) entries; and id(object) -> the canonical documented name."""
    entries: dict[str, list[tuple[str, str]]] = {}
    canonical: dict[int, str] = {}
    for ns in namespaces() + modules():
        mod = importlib.import_module(ns)
        rows = []
        for name in mod.__all__:
            obj = getattr(mod, name)
            kind = _kind(obj)
            rows.append((name, kind))
            if kind in ("class", "function") and id(obj) not in canonical:
                canonical[id(obj)] = f"{ns}.{name}"
        entries[ns] = rows
    return entries, canonical


def write_api(app) -> None:
    entries, canonical = build_inventory()
    app.env.pyjam_canonical = canonical
    outdir = os.path.join(HERE, "api")
    os.makedirs(outdir, exist_ok=True)
    pages = []
    for ns, rows in entries.items():
        mod = importlib.import_module(ns)
        title = f"``{ns}``"
        # a module named like a documented function (pyjam.hessian, pyjam.minimize) is not indexed as an
        # object, or the two would be one target
        clash = [":no-index:"] if _resolve_object(ns) is not mod or ns in {c for c in canonical.values()} else []
        lines = [title, "=" * len(title), "", f".. automodule:: {ns}", "   :no-members:"]
        lines += [f"   {c}" for c in clash] + ["", f".. currentmodule:: {ns}", ""]
        for kind, heading in _KINDS:
            names = [n for n, k in rows if k == kind]
            if not names:
                continue
            lines += [heading, "-" * len(heading), ""]
            if kind == "module":
                for n in names:
                    lines.append(f"* :mod:`{ns}.{n}` - {_first_line(getattr(mod, n))}")
                lines.append("")
                continue
            if kind != "data":
                lines += _summary_table(mod, names)
            for n in names:
                obj = getattr(mod, n)
                if kind == "data":
                    doc = ("The version of the installed package." if n == "__version__"
                           else _constant_doc(ns, n))
                    if doc is None and not _in_motion(app, ns):
                        logger.warning(f"public constant {ns}.{n} has no '#:' comment where it is defined")
                        doc = ""
                    lines += [f".. py:data:: {n}", f"   :value: {obj!r}", "", f"   {doc}", ""]
                    continue
                if canonical[id(obj)] != f"{ns}.{n}":
                    continue            # described on the page of its first namespace; the table links there
                if not (inspect.getdoc(obj) or "").strip():
                    logger.warning(f"public {kind} {ns}.{n} has no docstring")
                if kind == "class":
                    lines += [f".. autoclass:: {n}", "   :members:", "   :undoc-members:"]
                    if obj.__bases__ != (object,):
                        lines.append("   :show-inheritance:")
                    if any(b.__module__.startswith(TOP) and not b.__name__.startswith("_")
                           and not issubclass(b, BaseException) for b in obj.__bases__):
                        lines.append("   :inherited-members:")       # e.g. Store's reading methods
                    if dataclasses.is_dataclass(obj):
                        # the fields are described in the class's Attributes section; listed again by
                        # :undoc-members: they would appear twice, once without their description
                        lines.append(f"   :exclude-members: {', '.join(f.name for f in dataclasses.fields(obj))}")
                    lines.append("")
                else:
                    lines += [f".. autofunction:: {n}", ""]
        _write_if_changed(os.path.join(outdir, f"{ns}.rst"), "\n".join(lines) + "\n")
        pages.append(ns)
    primary = namespaces()
    index = ["API reference", "=============", "",
             "Generated from the ``__all__`` of each module. Everything in ``pyjam`` is importable as",
             "``pyjam.<name>``. An object exported by several modules is described once, on the first page",
             "that exports it (the public namespaces first); the other pages link to it.", "",
             ".. toctree::", "   :maxdepth: 1", "   :caption: Public namespaces", ""]
    index += [f"   {p}" for p in pages if p in primary]
    index += ["", ".. toctree::", "   :maxdepth: 1", "   :caption: All modules", ""]
    index += [f"   {p}" for p in pages if p not in primary]
    _write_if_changed(os.path.join(outdir, "index.rst"), "\n".join(index) + "\n")


def _in_motion(app, name: str) -> bool:
    return any(name == m or name.startswith(m + ".") for m in app.config.pyjam_docs_in_motion)


def _summary_table(mod, names: list[str]) -> list[str]:
    """A two-column table: the name (linked to its entry, wherever that is) and its docstring's first line
    (roles shown as literals, since the line is read out of its own module's context)."""
    out = [".. list-table::", "   :widths: 30 70", ""]
    for n in names:
        text = re.sub(r":[\w:]+:`~?([^`]+)`", r"``\1``", _first_line(getattr(mod, n))).replace("|", "\\|")
        out += [f"   * - :obj:`{n}`", f"     - {text}"]
    return out + [""]


def _first_line(obj) -> str:
    doc = inspect.getdoc(obj) or ""
    return doc.strip().splitlines()[0] if doc.strip() else ""


def scripts() -> list[str]:
    return sorted(f[:-3] for f in os.listdir(EXAMPLES) if f.endswith(".py"))


def write_scripts(app) -> None:
    outdir = os.path.join(HERE, "scripts")
    os.makedirs(outdir, exist_ok=True)
    names = scripts()
    for name in names:
        src = open(os.path.join(EXAMPLES, f"{name}.py"), encoding="utf-8").read()
        doc = _commands_as_code(ast.get_docstring(ast.parse(src)) or "")
        if not doc:
            logger.warning(f"examples/{name}.py has no docstring")
        title = f"``examples/{name}.py``"
        lines = [f".. _script-{name}:", "", title, "=" * len(title), "", ".. currentmodule:: pyjam", "", doc, "",
                 "Source", "------", "", f".. literalinclude:: ../../examples/{name}.py", "   :language: python",
                 ""]
        _write_if_changed(os.path.join(outdir, f"{name}.rst"), "\n".join(lines) + "\n")
    for stale in set(os.listdir(outdir)) - {f"{n}.rst" for n in names}:
        os.remove(os.path.join(outdir, stale))
    gallery = open(os.path.join(HERE, "gallery.md"), encoding="utf-8").read()
    for name in names:
        if f"scripts/{name}" not in gallery:
            logger.warning(f"examples/{name}.py is not in the gallery (docs/gallery.md): add it with the claim "
                           "it checks")


def _commands_as_code(doc: str) -> str:
    """Show the indented command lines of a script's docstring as shell code, not as a quoted paragraph.

    An indented block of command lines (``    python -P examples/...``) after a blank line, unless the
    paragraph before it ends in ``::`` (which already makes it a literal block)."""
    lines = doc.splitlines()
    out: list[str] = []
    prev = ""                                   # the last non-blank line before the current blank run
    i = 0
    while i < len(lines):
        line = lines[i]
        starts_block = (re.match(r"    (python|pyjam|mpirun|srun|sbatch) ", line) is not None and i > 0
                        and not lines[i - 1].strip() and not prev.rstrip().endswith("::"))
        if starts_block:
            out += [".. code-block:: bash", ""]
            while i < len(lines) and (lines[i].startswith("    ") or not lines[i].strip()):
                if not lines[i].strip() and (i + 1 >= len(lines) or not lines[i + 1].startswith("    ")):
                    break
                out.append(lines[i])
                i += 1
            prev = out[-1]
            continue
        out.append(line)
        if line.strip():
            prev = line
        i += 1
    return "\n".join(out)


def copy_notebook(app) -> None:
    src = os.path.join(EXAMPLES, NOTEBOOK)
    dst = os.path.join(HERE, NOTEBOOK)
    if not os.path.exists(dst) or open(src, "rb").read() != open(dst, "rb").read():
        shutil.copyfile(src, dst)


def _write_if_changed(path: str, text: str) -> None:
    if os.path.exists(path) and open(path, encoding="utf-8").read() == text:
        return                          # keep the mtime: Sphinx then does not re-read the page
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)


def generate(app) -> None:
    write_api(app)
    write_scripts(app)
    copy_notebook(app)


def _resolve_object(target: str):
    """The object named by a dotted path (``pyjam.results.JamResult.to_dict``), or None."""
    parts = target.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for p in parts[i:]:
                obj = getattr(obj, p)
        except AttributeError:
            return None
        return obj
    return None


def _contexts(node) -> list[str]:
    """Modules and classes a relative reference may be relative to, innermost first."""
    out = []
    modname, clsname = node.get("py:module") or "", node.get("py:class") or ""
    if modname and clsname:
        out.append(f"{modname}.{clsname}")
        cls = _resolve_object(f"{modname}.{clsname}")
        if cls is not None and getattr(cls, "__module__", None):
            out += [f"{cls.__module__}.{cls.__qualname__}", cls.__module__]
    m = None
    n = node
    while n is not None and m is None:              # "…/pyjam/hessian.py:docstring of pyjam.hessian.modes"
        m = re.search(r"docstring of ([\w.]+)", n.source or "")
        n = n.parent
    if m:
        parts = m[1].split(".")
        out += [".".join(parts[:i]) for i in range(len(parts) - 1, 0, -1)]
    if modname:
        out.append(modname)
    return out


def resolve_alias(app, env, node, contnode):
    """Resolve a reference to another name of a documented object (``pyjam.space.Box`` -> ``pyjam.Box``),
    or a relative one written in a docstring of a re-exported object (``:func:`wrap_strain``` in
    ``pyjam.space.Box``, documented as ``pyjam.Box``)."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "").lstrip("~.")
    canonical = getattr(env, "pyjam_canonical", {})
    tries = [target] if target.startswith(f"{TOP}.") else []
    tries += [f"{ctx}.{target}" for ctx in _contexts(node)] + [f"{TOP}.{target}"]
    domain = env.get_domain("py")
    for full in dict.fromkeys(tries):
        head, _, member = full.rpartition(".")
        obj = _resolve_object(full)
        owner = _resolve_object(head) if head else None
        if obj is None and dataclasses.is_dataclass(owner) and member in {f.name for f in dataclasses.fields(owner)}:
            obj = owner                             # a field without a default is no class attribute
        if obj is None:
            continue
        cands = [canonical[id(obj)]] if id(obj) in canonical else []
        if owner is not None and id(owner) in canonical:            # a member of a documented class
            cands.append(f"{canonical[id(owner)]}.{member}")
        if inspect.ismodule(obj):
            cands.append(obj.__name__)
        cands.append(full)
        if (owner is not None and id(owner) in canonical and dataclasses.is_dataclass(owner)
                and member in {f.name for f in dataclasses.fields(owner)}):
            cands.append(canonical[id(owner)])      # a field: described in its class's Attributes section
        for new in dict.fromkeys(cands):
            for role in ("obj", "class", "func", "meth", "attr", "data", "mod", "exc"):
                ref = domain.resolve_xref(env, node["refdoc"], app.builder, role, new, node, contnode)
                if ref is not None:
                    return ref
    return None


def setup(app):
    app.add_config_value("pyjam_docs_in_motion", [], "env")
    app.connect("builder-inited", generate)
    app.connect("missing-reference", resolve_alias)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}

