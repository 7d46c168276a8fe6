"""The README's API table lists exactly ``wavemoire.__all__``, each with its true signature; docs stand alone."""

from __future__ import annotations

import inspect
import numbers
import re
from pathlib import Path

import wavemoire as wm

ROOT = Path(__file__).parent.parent


def render(name: str, obj) -> str:
    """``name(a, b=1, *, c=None)`` from the object's signature (defaults shown when they are plain values)."""
    if not callable(obj):
        return f"{name} = {obj!r}"
    if inspect.isclass(obj) and hasattr(obj, "_fields"):  # a NamedTuple
        return f"{name}({', '.join(obj._fields)})"
    target = obj.__init__ if inspect.isclass(obj) else obj
    if inspect.isclass(obj) and (issubclass(obj, Warning) or target is object.__init__):
        return name
    parts, star = [], False
    for p in inspect.signature(target).parameters.values():
        if p.name == "self":
            continue
        if p.kind == p.KEYWORD_ONLY and not star:
            parts.append("*")
            star = True
        if p.kind == p.VAR_KEYWORD:
            parts.append("**" + p.name)
            continue
        if p.default is p.empty:
            parts.append(p.name)
            continue
        d = p.default
        plain = d is None or isinstance(d, (bool, str, numbers.Number)) or (
            isinstance(d, tuple) and all(isinstance(x, numbers.Number) for x in d))
        parts.append(f"{p.name}={d!r}" if plain else f"{p.name}=...")
    return f"{name}({', '.join(parts)})"


def readme_rows() -> dict[str, str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Public API", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        m = re.match(r"\| `([^`]+)` \|", line)
        if m:
            entry = m.group(1)
            rows[re.match(r"[A-Za-z_][A-Za-z_0-9]*", entry).group(0)] = entry
    return rows


def test_api_table_lists_all_exports_with_their_signatures():
    rows = readme_rows()
    assert sorted(rows) == sorted(wm.__all__)
    for name, entry in rows.items():
        assert entry == render(name, getattr(wm, name)), name


def test_exports_exist_and_version_comes_from_the_package_metadata():
    from importlib.metadata import version

    assert all(hasattr(wm, n) for n in wm.__all__)
    assert wm.__version__ == version("wavemoire")


def test_readme_and_docs_stand_alone():
    # A user's clone has no ../shared and no DESIGN.md: the repository's docs must not point there.
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = path.read_text()
        assert "../shared" not in text and "DESIGN.md" not in text, path
    for link in re.findall(r"\]\(([^)#]+)", (ROOT / "docs" / "README.md").read_text()):
        if not link.startswith("http"):
            assert (ROOT / "docs" / link).exists(), link
