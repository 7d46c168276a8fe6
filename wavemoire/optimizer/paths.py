"""Parameters of a scene named by dotted paths, the same strings the command line takes:
``"layers[0].pattern.pitch"`` (a leaf), ``"layers[0].pattern.pitch[1]"`` (one element of it), ``"gaps[0]"``,
``"eye.focus_distance"``, ``"view_angle[0]"``; aliases ``"focus"`` (``eye.focus_distance``) and ``"theta"``
(``view_angle[0]``). A changed scene is the same scene with one leaf replaced (``eqx.tree_at``): it keeps its plan
and compiles to the same program (docs/optimize.md)."""

from __future__ import annotations

import inspect
import itertools
import re
from dataclasses import dataclass

import equinox as eqx
import jax.numpy as jnp
import numpy as np

__all__ = ["Path", "parse_path", "check_values", "ALIASES"]

CHECKED_SCENES = 64
"""Most combinations of the axes' values that :func:`check_values` sets into the scene and checks."""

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


def _constructed(module):
    """``module`` made again by its constructor from its current fields (its checks run on them); a module whose
    constructor's arguments are not all fields is left as it is."""
    names = [n for n in inspect.signature(type(module).__init__).parameters if n != "self"]
    fields = getattr(module, "__dataclass_fields__", {})
    if not names or any(n not in fields for n in names):
        return module
    return type(module)(**{n: getattr(module, n) for n in names})


def _check_scene(fn, scene, path: Path) -> None:
    """Every module on ``path`` rebuilt through its constructor, then the scene's own checks
    (:meth:`~wavemoire.Scene.checked`): what a value set by ``eqx.tree_at`` skipped."""
    from ..layers.scene import Scene

    obj = scene
    for kind, value in path.steps[:-1]:
        obj = getattr(obj, value) if kind == "attr" else obj[value]
        if isinstance(obj, eqx.Module) and not isinstance(obj, Scene):
            _constructed(obj)
    fields = {n: getattr(scene, n) for n in inspect.signature(Scene.__init__).parameters if n != "self"}
    Scene.checked(type(scene).__name__, **fields)


def _candidates(values: np.ndarray) -> np.ndarray:
    """The values of an axis to check: all of a short axis, else the rows holding each component's least and
    largest value (the constructors' bounds are on single values or their differences: a box's corners hold their
    extremes)."""
    v = np.asarray(values, float)
    if len(v) <= 4:
        return v
    flat = v.reshape(len(v), -1)
    rows = np.unique(np.concatenate([np.argmin(flat, axis=0), np.argmax(flat, axis=0)]))
    return v[rows]


def check_values(fn: str, scene, specs) -> None:
    """Refuse, before any work, parameter values the constructors refuse (a ``ValueError`` naming the path, the
    value and the constructor's reason): each combination of the axes' candidate values (their extremes,
    :func:`_candidates`; at most :data:`CHECKED_SCENES`, else each axis's on its own) set into the concrete
    ``scene``, every module on the path rebuilt and the scene's checks re-run. ``specs``: ``[(Path, values (n,
    *leaf)), ...]``."""
    per_axis = [[(path, value) for value in _candidates(values)] for path, values in specs]
    combos = list(itertools.islice(itertools.product(*per_axis), CHECKED_SCENES + 1))
    if len(combos) > CHECKED_SCENES:
        combos = [(pick,) for axis in per_axis for pick in axis]
    for combo in combos:
        s = scene
        for path, value in combo:
            s = path.set(s, np.reshape(value, np.shape(path.get(s))))
        for path, value in combo:
            try:
                _check_scene(fn, s, path)
            except ValueError as err:
                what = ", ".join(f"{p.text} = {np.asarray(v).tolist()}" for p, v in combo)
                raise ValueError(f"{fn}: {what}: {err}") from None
