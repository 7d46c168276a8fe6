"""Parameters of a scene named by dotted paths, the same strings the command line takes:
``"layers[0].pattern.pitch"`` (a leaf), ``"layers[0].pattern.pitch[1]"`` (one element of it), ``"gaps[0]"``,
``"eye.focus_distance"``, ``"view_angle[0]"``; aliases ``"focus"`` (``eye.focus_distance``) and ``"theta"``
(``view_angle[0]``). A changed scene is the same scene with one leaf replaced (``eqx.tree_at``): it keeps its plan
and compiles to the same program (docs/optimize.md)."""

from __future__ import annotations

import re
from dataclasses import dataclass

import equinox as eqx
import jax.numpy as jnp
import numpy as np

__all__ = ["Path", "parse_path", "ALIASES"]

ALIASES = {"focus": "eye.focus_distance", "theta": "view_angle[0]"}
_STEP = re.compile(r"\.?([A-Za-z_][A-Za-z_0-9]*)|\[(-?\d+)\]")


def _fields(obj) -> list[str]:
    """The traced (array or module) fields of a module, for error messages."""
    names = []
    for name, spec in getattr(obj, "__dataclass_fields__", {}).items():
        value = getattr(obj, name, None)
        if (isinstance(value, eqx.Module | tuple | jnp.ndarray) and not spec.metadata.get("static", False)
                and not name.startswith("_")):
            names.append(name)
    return names


@dataclass(frozen=True)
class Path:
    """A parsed parameter path: attribute names and indices down to an array leaf, and an optional element index
    into it (``element``, static)."""

    text: str
    steps: tuple
    element: int | None

    def leaf(self, scene):
        obj = scene
        for kind, value in self.steps:
            obj = getattr(obj, value) if kind == "attr" else obj[value]
        return obj

    def get(self, scene):
        """The parameter's value (an array; a scalar for an element)."""
        leaf = self.leaf(scene)
        return leaf if self.element is None else leaf[self.element]

    def set(self, scene, value):
        """The scene with the parameter replaced by ``value`` (traced values welcome; same dtype as the leaf)."""
        leaf = self.leaf(scene)
        value = jnp.asarray(value, leaf.dtype)
        new = value if self.element is None else leaf.at[self.element].set(value)
        return eqx.tree_at(self.leaf, scene, new)


def parse_path(fn: str, scene, text: str, *, scalar: bool = False) -> Path:
    """Parse ``text`` against ``scene`` (a ``ValueError`` naming the path and what is allowed when it does not lead
    to a floating-point leaf; with ``scalar``, to one number)."""
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"{fn}: a parameter path must be a non-empty string such as 'layers[0].pattern.pitch[0]'; "
                         f"got {text!r}")
    full = ALIASES.get(text.strip(), text.strip())
    pos, raw = 0, []
    for m in _STEP.finditer(full):
        if m.start() != pos:
            break
        raw.append(("attr", m.group(1)) if m.group(1) else ("index", int(m.group(2))))
        pos = m.end()
    if pos != len(full) or not raw or raw[0][0] != "attr":
        raise ValueError(f"{fn}: parameter {text!r} is not a dotted path such as 'layers[0].pattern.pitch[0]' "
                         f"(attribute names, [index] after a sequence or an array)")
    obj, steps, done = scene, [], ""
    for i, (kind, value) in enumerate(raw):
        if isinstance(obj, jnp.ndarray):
            rest = raw[i:]
            if len(rest) != 1 or kind != "index":
                raise ValueError(f"{fn}: parameter {text!r}: {done or 'the scene'} is an array; only one [index] may "
                                 f"follow it")
            n = obj.shape[0] if obj.ndim else 0
            if obj.ndim != 1 or not -n <= value < n:
                raise ValueError(f"{fn}: parameter {text!r}: index {value} is out of range for {done} (shape "
                                 f"{tuple(obj.shape)})")
            return _checked(fn, text, Path(text, tuple(steps), value % n), obj, scalar)
        if kind == "attr":
            names = _fields(obj)
            if value not in names:
                where = done or "the scene"
                raise ValueError(f"{fn}: parameter {text!r}: {where} ({type(obj).__name__}) has no parameter "
                                 f"{value!r}; it has {names}")
            obj = getattr(obj, value)
        else:
            if not isinstance(obj, tuple) or not -len(obj) <= value < len(obj):
                raise ValueError(f"{fn}: parameter {text!r}: {done} is not a sequence with index {value}"
                                 + (f" (it holds {len(obj)})" if isinstance(obj, tuple) else ""))
            value %= len(obj)
            obj = obj[value]
        steps.append((kind, value))
        done += f".{value}" if kind == "attr" and done else (value if kind == "attr" else f"[{value}]")
    if not isinstance(obj, jnp.ndarray):
        raise ValueError(f"{fn}: parameter {text!r} leads to a {type(obj).__name__}, not a number; its parameters: "
                         f"{_fields(obj)}")
    return _checked(fn, text, Path(text, tuple(steps), None), obj, scalar)


def _checked(fn, text, path, leaf, scalar):
    if not jnp.issubdtype(leaf.dtype, jnp.floating):
        raise ValueError(f"{fn}: parameter {text!r} is not a real floating-point value (dtype {leaf.dtype})")
    if scalar and path.element is None and np.ndim(leaf) != 0:
        raise ValueError(f"{fn}: parameter {text!r} holds {np.size(leaf)} numbers (shape {tuple(leaf.shape)}); name "
                         f"one element, e.g. '{text}[0]'")
    return path
