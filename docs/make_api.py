"""Write docs/api.md, the API reference, from the docstrings (standard library only).

    python docs/make_api.py            # rewrite docs/api.md
    python docs/make_api.py --check    # exit 1 if docs/api.md is not up to date

Walks the public names (``__all__``) of ``mesh_sim``, ``reduced_model``, ``pipeline`` and
their public submodules (a module whose name starts with ``_`` is private; the command-line
handlers in ``pipeline.commands`` are documented by ``rbcshear COMMAND --help`` instead)
and writes, grouped by module: the module's first docstring paragraph, then for each name
its signature and the first paragraph of its docstring. A name a package re-exports from a
submodule is listed with a link to where it is defined. Data (constants) show their value
and the ``#:`` comment above their definition, if any.

tests/unit/test_api_reference.py checks that the committed page equals a fresh one and that
every public function and class has a docstring.
"""
from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
API_PAGE = ROOT / "docs" / "api.md"
PACKAGES = ("mesh_sim", "reduced_model", "pipeline")
#: module prefixes left out of the reference (with the reason stated in the page's header)
EXCLUDED = ("pipeline.commands", "pipeline.__main__")
#: a value's text is cut to this length
MAX_VALUE_CHARS = 100

HEADER = """# API reference

Generated from the docstrings by `python docs/make_api.py` (do not edit by hand;
`tests/unit/test_api_reference.py` fails when this page is out of date). For each module of
`mesh_sim`, `reduced_model` and `pipeline`: its purpose, then every public name (its
`__all__`) with its signature and the first paragraph of its docstring; `help(name)` has the
rest. A package's names are imported from their submodules on first use, so
`from reduced_model import classify` and `from reduced_model.observables import classify`
are the same function. The command-line handlers (`pipeline.commands`) are documented by
`rbcshear COMMAND --help`. Start with the tutorial, `docs/tutorial.md`.
"""


def public_modules() -> list[str]:
    """Names of the packages and their public submodules, sorted, the excluded ones left out."""
    names = []
    for package in PACKAGES:
        names.append(package)
        pkg = importlib.import_module(package)
        for info in pkgutil.walk_packages(pkg.__path__, prefix=package + "."):
            if any(part.startswith("_") for part in info.name.split(".")):
                continue
            if any(info.name == e or info.name.startswith(e + ".") for e in EXCLUDED):
                continue
            names.append(info.name)
    return sorted(names)


def first_paragraph(doc: str | None) -> str:
    """The first paragraph of a docstring, its lines joined (empty when there is none)."""
    if not doc:
        return ""
    text = inspect.cleandoc(doc)
    return " ".join(line.strip() for line in text.split("\n\n", 1)[0].splitlines())


def own_docstring(obj) -> str | None:
    """The docstring written for ``obj`` itself: not one inherited from a base class, nor the
    signature a dataclass makes up when it has none."""
    target = getattr(obj, "py_func", obj)  # a numba dispatcher: the Python function
    if inspect.isclass(target):
        doc = target.__dict__.get("__doc__")
        if doc and doc.startswith(target.__name__ + "("):
            return None  # dataclass's generated text, not a docstring
        return doc
    return getattr(target, "__doc__", None)


def _clean(text: str) -> str:
    """A signature or value without what changes from run to run or checkout to checkout
    (object addresses, the checkout's path: written ``<repo>``)."""
    return re.sub(r" at 0x[0-9a-fA-F]+", "", text).replace(str(ROOT), "<repo>")


def signature_of(obj) -> str:
    """``(arguments) -> result`` of a function or class, or "" when inspect cannot tell."""
    target = getattr(obj, "py_func", obj)
    try:
        text = _clean(str(inspect.signature(target)))
    except (TypeError, ValueError):
        return ""
    return text.removesuffix(" -> None") if inspect.isclass(target) else text


def kind_of(obj) -> str:
    if inspect.isclass(obj):
        return "class"
    if callable(obj):
        return "function"
    return "data"


def defined_in(obj, module_name: str) -> str:
    """The module that defines ``obj`` (functions and classes), else ``module_name``."""
    target = getattr(obj, "py_func", obj)
    if inspect.isclass(target) or inspect.isfunction(target):
        return target.__module__
    return module_name


def data_comment(module, name: str) -> str:
    """The ``#:`` comment lines just above ``name``'s definition in ``module``'s source."""
    try:
        lines = inspect.getsource(module).splitlines()
    except (OSError, TypeError):
        return ""
    pattern = re.compile(rf"^{re.escape(name)}\s*(:[^=]*)?=")
    for i, line in enumerate(lines):
        if pattern.match(line):
            comment = []
            k = i - 1
            while k >= 0 and lines[k].startswith("#:"):
                comment.insert(0, lines[k][2:].strip())
                k -= 1
            return " ".join(comment)
    return ""


def value_text(value) -> str:
    if isinstance(value, (set, frozenset)):       # a set's order changes from run to run
        text = f"{type(value).__name__}({{{', '.join(repr(v) for v in sorted(value, key=repr))}}})"
    else:
        text = _clean(repr(value)).replace("\n", " ")
    return text if len(text) <= MAX_VALUE_CHARS else text[:MAX_VALUE_CHARS - 1] + "…"


def anchor(heading: str) -> str:
    """The anchor GitHub gives the heading ``## `heading` ``: lower case, punctuation but
    ``-`` and ``_`` dropped."""
    return re.sub(r"[^a-z0-9_-]", "", heading.lower().replace(" ", "-"))


def entries(module_name: str):
    """(name, obj, kind, defining module) for every name in the module's ``__all__``."""
    module = importlib.import_module(module_name)
    for name in getattr(module, "__all__", ()):
        obj = getattr(module, name)
        if inspect.ismodule(obj) and hasattr(obj, name):
            # a package's name shadowed by its submodule of the same name once that is
            # imported (mesh_sim.minimize): the name meant is the submodule's
            obj = getattr(obj, name)
        yield name, obj, kind_of(obj), defined_in(obj, module_name)


def module_section(module_name: str) -> list[str]:
    module = importlib.import_module(module_name)
    out = [f"## `{module_name}`", ""]
    summary = first_paragraph(module.__doc__)
    if summary:
        out += [summary, ""]
    here, elsewhere = [], []
    for name, obj, kind, home in entries(module_name):
        (here if home == module_name else elsewhere).append((name, obj, kind, home))
    if elsewhere:
        links = ", ".join(f"[`{n}`](#{anchor(f'{h}.{n}')})" for n, _, _, h in elsewhere)
        out += [f"Exports (defined in submodules): {links}.", ""]
    for name, obj, kind, _ in here:
        if kind == "data":
            out += [f"### `{module_name}.{name}`", "", f"`{name} = {value_text(obj)}`"]
            comment = data_comment(module, name)
            out += ["", comment] if comment else []
        else:
            prefix = "class " if kind == "class" else ""
            out += [f"### `{module_name}.{name}`", "", f"`{prefix}{name}{signature_of(obj)}`"]
            doc = first_paragraph(own_docstring(obj))
            out += ["", doc] if doc else []
        out.append("")
    return out


def api_text() -> str:
    """The whole page."""
    modules = public_modules()
    lines = [HEADER, "## Modules", ""]
    lines += [f"- [`{m}`](#{anchor(m)})" for m in modules]
    lines.append("")
    for m in modules:
        lines += module_section(m)
    return "\n".join(lines).rstrip("\n") + "\n"


def undocumented() -> list[str]:
    """``module.name`` of every public function or class without its own docstring."""
    missing = []
    for module_name in public_modules():
        for name, obj, kind, home in entries(module_name):
            if home == module_name and kind != "data" and not first_paragraph(own_docstring(obj)):
                missing.append(f"{module_name}.{name}")
    return missing


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = api_text()
    if "--check" in argv:
        current = API_PAGE.read_text(encoding="utf-8") if API_PAGE.exists() else ""
        if current != text:
            print(f"{API_PAGE.relative_to(ROOT)} is out of date: run python docs/make_api.py")
            return 1
        return 0
    API_PAGE.write_text(text, encoding="utf-8")
    print(f"wrote {API_PAGE.relative_to(ROOT)} ({len(text.splitlines())} lines)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
