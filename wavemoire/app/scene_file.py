"""Scenes from TOML files: ``load_scene(path)``, ``default_scene()`` and ``scene_dict(scene)`` (the scene as loaded,
in SI units, JSON-ready).

The file mirrors the constructors (README, "Scene files"): ``[viewer]`` (the eye's distance to the front layer and
its viewing angle), ``[eye]``, ``[light]``, optional ``[window]`` and ``[render]`` (route, facet method, line filter),
and one ``[[layer]]`` per layer, front to back, each with a ``pattern`` table (``type`` = ``"Lines"``, ``"PenTile"``,
``"RGBStripe"``, ``"ITOMesh"`` or ``"MetalMesh"`` and that constructor's parameters), an optional ``material`` table (``type`` = ``"Amplitude"``,
``"Phase"`` or ``"ThinFilm"``), an optional ``surface`` table (``type`` = a mesh builder, ``"flat_rectangle"``,
``"cylindrical_cap"``, ``"spherical_cap"``, ``"curved_panel"``, with its parameters, or ``"mesh"`` with a ``path``
relative to the scene file) and the ``gap`` to the next layer behind. Values are SI; a key may carry a unit suffix that the loader converts: lengths ``_m``, ``_mm``, ``_um``,
``_nm``; angles ``_rad``, ``_deg``; the band ``_per_mm``. Every key is checked (unknown keys, types, required keys,
finite values and ranges) and each error is one line naming the key and what is allowed. TOML is parsed by
``tomllib``: nothing is evaluated, nothing is unpickled.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import tomllib
from importlib import resources
from pathlib import Path

import equinox as eqx
import numpy as np

from ..eye.model import Eye
from ..mesh.surfaces import curved_panel, cylindrical_cap, flat_rectangle, load_mesh, spherical_cap
from ..retina.line_filter import LineFilter
from ..retina.spectrum import METHODS
from ..layers.layer import Layer
from ..layers.materials import Amplitude, Phase, ThinFilm
from ..layers.patterns import COLOURS, ITOMesh, Lines, MetalMesh, PenTile, RGBStripe
from ..layers.scene import COHERENCE, ROUTES, Scene, Window


__all__ = ["load_scene", "default_scene", "scene_dict", "SceneFileError", "DEFAULT_SCENE"]

DEFAULT_SCENE = "default.toml"

UNITS = {
    "length": {"m": 1.0, "mm": 1e-3, "um": 1e-6, "nm": 1e-9},
    "angle": {"rad": 1.0, "deg": math.pi / 180},
    "frequency": {"per_m": 1.0, "per_mm": 1e3},
    None: {},
}


class SceneFileError(ValueError):
    """A scene file that cannot be loaded (one line: the file, the key, what is allowed)."""


REQUIRED = object()
SIGNATURE = object()


@dataclasses.dataclass(frozen=True)
class Key:
    """One key of a table: its kind (``number``, ``pair``, ``numbers``, ``bool``, ``int``, ``choice``,
    ``choices``, ``string``, ``number_or_pair``), its dimension (for unit suffixes), its range and its default:
    ``SIGNATURE`` (the constructor's own default, or required where it has none; the usual case), ``REQUIRED``, or
    a value the file format sets itself (where the key is not a constructor's parameter or means something else)."""

    kind: str
    dimension: str | None = None
    range: str = "any"  # "positive", "nonnegative", "unit" (0, 1], "closed_unit" [0, 1], "any"
    default: object = SIGNATURE
    choices: tuple = ()
    param: str | None = None  # the constructor's parameter name, if not the key


def _signature_default(ctors, name):
    """The default of parameter ``name`` in the first of ``ctors`` that takes it (``REQUIRED`` where it has none):
    the constructors are the one home of every default."""
    for ctor in ctors if isinstance(ctors, tuple) else (ctors,):
        parameter = inspect.signature(ctor).parameters.get(name)
        if parameter is not None:
            return REQUIRED if parameter.default is inspect.Parameter.empty else parameter.default
    raise AssertionError(f"no constructor among {ctors} takes {name!r}")


RANGES = {"positive": ("> 0", lambda v: v > 0), "nonnegative": (">= 0", lambda v: v >= 0),
          "unit": ("in (0, 1]", lambda v: 0 < v <= 1), "closed_unit": ("in [0, 1]", lambda v: 0 <= v <= 1),
          "rtol": ("in [1e-8, 0.5]", lambda v: 1e-8 <= v <= 0.5),
          "any": ("finite", lambda v: True)}

LENGTH, ANGLE = "length", "angle"
SECTIONS = {
    "viewer": {"distance": Key("number", LENGTH, "positive"),
               "view_angle": Key("pair", ANGLE, "any")},
    "eye": {"pupil": Key("number", LENGTH, "positive", param="pupil_diameter"),
            "focus": Key("number", LENGTH, "positive", None, param="focus_distance"),  # None: the viewing distance
            "eye_length": Key("number", LENGTH, "positive"),
            "chromatic": Key("bool"),
            "pupil_edge": Key("number", LENGTH, "nonnegative")},
    "light": {"wavelengths": Key("numbers", LENGTH, "positive"),
              "coherence": Key("choice", choices=COHERENCE),
              "realizations": Key("int", range="positive")},
    "window": {"size": Key("pair", LENGTH, "positive", None), "dx": Key("number", LENGTH, "positive", None),
               "periodic": Key("bool"), "center": Key("pair", LENGTH, "any"),
               "band": Key("number", "frequency", "positive")},
    "render": {"route": Key("choice", default="auto", choices=("auto",) + ROUTES),  # "auto": Scene's route=None
               "method": Key("choice", choices=METHODS),
               "line_filter": Key("bool", default=False), "rtol": Key("number", None, "rtol")},
}
RENAMED = {"[window]": {"pitch": "dx"}}  # keys renamed, refused with the new name
# The constructors whose signatures give each section's defaults ([window] size and dx have none: both or neither;
# a bool line_filter stands for LineFilter() or None).
SECTION_CONSTRUCTORS = {"viewer": Scene, "eye": Eye, "light": Scene, "window": (Window, Scene), "render": Scene}
LAYER = {"name": Key("string", default=""), "emitter": Key("bool", default=False),
         "gap": Key("number", LENGTH, "nonnegative", None), "pattern": Key("table", default=REQUIRED),
         "material": Key("table", default=None), "surface": Key("table", default=None)}
_PLACED = {"pitch": Key("pair", LENGTH, "positive"), "angle": Key("number", ANGLE, "any"),
           "offset": Key("pair", LENGTH, "any")}
"""The keys of a pattern on a 2-D lattice: its pitch, angle and offset."""
_SUBPIXELS = {"channels": Key("choices", choices=COLOURS), **{c: Key("pair", LENGTH, "positive") for c in COLOURS}}
"""A pixel pattern's lit colours and each subpixel's box."""
PATTERNS = {
    "Lines": (Lines, {"pitch": Key("number", LENGTH, "positive"), "angle": Key("number", ANGLE, "any"),
                      "offset": Key("number", LENGTH, "any"), "duty": Key("number", None, "unit")}),
    "PenTile": (PenTile, {**_PLACED, **_SUBPIXELS}),
    "ITOMesh": (ITOMesh, {**_PLACED, "kind": Key("choice", choices=("rect", "diamond")),
                          "gap": Key("number", LENGTH, "positive")}),
    "MetalMesh": (MetalMesh, {**_PLACED, "linewidth": Key("number", LENGTH, "positive"),
                              "kind": Key("choice", choices=("square", "diamond"))}),
    "RGBStripe": (RGBStripe, {**_PLACED, **_SUBPIXELS}),
}


def _surface_keys(ctor, signed=(), skip=()) -> dict[str, Key]:
    """A surface builder's keys, from its signature: counts (``int``) are positive integers, the rest lengths,
    positive except those in ``signed``."""
    keys = {}
    for name, parameter in inspect.signature(ctor).parameters.items():
        if name in skip:
            continue
        integer = parameter.annotation in (int, "int")
        keys[name] = Key("int", range="positive") if integer else Key("number", LENGTH, "any" if name in signed
                                                                      else "positive")
    return keys


SURFACES = {
    "flat_rectangle": (flat_rectangle, _surface_keys(flat_rectangle, skip=("z",))),
    "cylindrical_cap": (cylindrical_cap, _surface_keys(cylindrical_cap)),
    "spherical_cap": (spherical_cap, _surface_keys(spherical_cap)),
    "curved_panel": (curved_panel, _surface_keys(curved_panel, signed=("sag",))),
    "mesh": (None, {"path": Key("string", default=REQUIRED)}),
}
MATERIALS = {
    "Amplitude": (Amplitude, {"transmission": Key("number_or_pair", None, "any")}),
    "Phase": (Phase, {"thickness": Key("number", LENGTH, "positive"),
                      "index": Key("number", None, "positive"),
                      "surround": Key("number", None, "positive")}),
    "ThinFilm": (ThinFilm, {"thickness": Key("number", LENGTH, "positive"),
                            "index": Key("number", None, "positive"),
                            "substrate": Key("number", None, "positive"),
                            "cover": Key("number", None, "positive")}),
}


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _describe(v) -> str:
    kind = {bool: "a boolean", str: "a string", dict: "a table", list: "an array"}.get(type(v))
    return f"{kind} {v!r}" if kind and not isinstance(v, dict) else (kind or repr(v))


class _Reader:
    def __init__(self, source: str):
        self.source = source

    def fail(self, where: str, message: str):
        raise SceneFileError(f"{self.source}: {where}: {message}")

    def table(self, where: str, data, keys: dict[str, Key], skip=(), ctor=None) -> dict:
        """The table's values in SI, by constructor parameter name; defaults filled in (``SIGNATURE`` ones from
        the signature of ``ctor``, a constructor or a tuple of them)."""
        if not isinstance(data, dict):
            self.fail(where, f"must be a table; got {_describe(data)}")
        given = {}
        for raw, value in data.items():
            if raw in skip:
                continue
            base, unit = self._split(where, raw, keys)
            if base in given:
                self.fail(where, f"{raw!r}: {base!r} is given twice (with different unit suffixes)")
            given[base] = (raw, value, unit)
        out = {}
        for base, key in keys.items():
            default = key.default
            if default is SIGNATURE:
                default = _signature_default(ctor, key.param or base)
            if base in given:
                raw, value, unit = given[base]
                out[key.param or base] = self.value(where, raw, value, key, unit)
            elif default is REQUIRED:
                suffixes = "/".join(f"{base}_{u}" for u in UNITS[key.dimension])
                self.fail(where, f"missing required key {base!r}" + (f" (or {suffixes})" if suffixes else ""))
            else:
                out[key.param or base] = default
        return out

    def _split(self, where, raw: str, keys: dict[str, Key]):
        if raw in keys:
            return raw, 1.0
        for base, key in keys.items():
            for suffix, factor in UNITS[key.dimension].items():
                if raw == f"{base}_{suffix}":
                    return base, factor
        for old, new in RENAMED.get(where, {}).items():
            if raw == old or raw.startswith(old + "_"):
                self.fail(where, f"{raw!r}: the key is now {new + raw[len(old):]!r} (one name per concept: the "
                                 f"sample pitch of a grid is dx; pitch is a pattern's period)")
        allowed = ", ".join(keys)
        self.fail(where, f"unknown key {raw!r}; allowed: {allowed} (lengths may end in _m/_mm/_um/_nm, angles in "
                         f"_rad/_deg, band in _per_mm)")

    def value(self, where, raw, v, key: Key, factor: float):
        name = f"{raw!r}"
        rng, ok = RANGES[key.range]

        def number(x, what=name):
            if not _is_number(x):
                self.fail(where, f"{what} must be a number; got {_describe(x)}")
            try:
                x = float(x) * factor
            except OverflowError:  # an integer of hundreds of digits
                x = math.inf
            if not math.isfinite(x):
                self.fail(where, f"{what} must be finite; got {x}")
            if not ok(x):
                self.fail(where, f"{what} must be {rng}; got {x:g}")
            return x

        if key.kind == "number":
            return number(v)
        if key.kind in ("pair", "numbers", "number_or_pair"):
            if key.kind == "number_or_pair" and _is_number(v):
                return number(v)
            if not isinstance(v, list) or (key.kind != "numbers" and len(v) != 2) or not v:
                shape = "a non-empty array of numbers" if key.kind == "numbers" else "an array of two numbers"
                self.fail(where, f"{name} must be {shape}; got {_describe(v)}")
            values = tuple(number(x, f"{name}[{i}]") for i, x in enumerate(v))
            return complex(*values) if key.kind == "number_or_pair" else values
        if key.kind == "bool":
            if not isinstance(v, bool):
                self.fail(where, f"{name} must be true or false; got {_describe(v)}")
            return v
        if key.kind == "int":
            if not isinstance(v, int) or isinstance(v, bool) or (key.range == "positive" and v < 1):
                self.fail(where, f"{name} must be an integer >= 1; got {_describe(v)}")
            return v
        if key.kind == "string":
            if not isinstance(v, str):
                self.fail(where, f"{name} must be a string; got {_describe(v)}")
            return v
        if key.kind == "choice":
            if v not in key.choices:
                self.fail(where, f"{name} must be one of {list(key.choices)}; got {_describe(v)}")
            return v
        if key.kind == "choices":
            if not isinstance(v, list) or not v or any(x not in key.choices for x in v) or len(set(v)) != len(v):
                self.fail(where, f"{name} must be an array of distinct names among {list(key.choices)}; got "
                                 f"{_describe(v)}")
            return tuple(v)
        if key.kind == "table":
            return v
        raise AssertionError(key.kind)

    def typed(self, where, data, kinds: dict, base: Path | None = None):
        if not isinstance(data, dict):
            self.fail(where, f"must be a table with a 'type' key; got {_describe(data)}")
        kind = data.get("type")
        if kind not in kinds:
            self.fail(where, f"'type' must be one of {list(kinds)}; got {_describe(kind) if 'type' in data else 'none'}")
        cls, keys = kinds[kind]
        params = self.table(where, data, keys, skip=("type",), ctor=cls)
        if kind == "mesh":  # a mesh file, relative to the scene file (and inside its folder) unless absolute
            path = Path(params["path"])
            if not path.is_absolute() and base is not None:
                if not (base / path).resolve().is_relative_to(base.resolve()):
                    self.fail(where, f"'path' {params['path']!r} leads out of the scene file's folder; a relative "
                                     f"mesh path stays inside it (give an absolute path to use another)")
                path = base / path
        try:
            if kind == "mesh":
                return load_mesh(path)
            return cls(**params)
        except ValueError as err:
            self.fail(where, str(err))


def _scene_from(data: dict, source: str, base: Path | None = None) -> Scene:
    r = _Reader(source)
    allowed = set(SECTIONS) | {"layer"}
    for name in data:
        if name not in allowed:
            r.fail(f"[{name}]", f"unknown section; allowed: {', '.join(f'[{s}]' for s in SECTIONS)}, [[layer]]")
    for name in ("viewer", "eye"):
        if name not in data:
            r.fail(f"[{name}]", "missing required section")
    viewer = r.table("[viewer]", data["viewer"], SECTIONS["viewer"], ctor=SECTION_CONSTRUCTORS["viewer"])
    eye_args = r.table("[eye]", data["eye"], SECTIONS["eye"], ctor=SECTION_CONSTRUCTORS["eye"])
    if eye_args["focus_distance"] is None:
        eye_args["focus_distance"] = viewer["distance"]  # focused on the front layer
    light = r.table("[light]", data.get("light", {}), SECTIONS["light"], ctor=SECTION_CONSTRUCTORS["light"])
    window = r.table("[window]", data.get("window", {}), SECTIONS["window"], ctor=SECTION_CONSTRUCTORS["window"])
    options = r.table("[render]", data.get("render", {}), SECTIONS["render"], ctor=SECTION_CONSTRUCTORS["render"])
    layers = data.get("layer")
    if not isinstance(layers, list) or not layers:
        r.fail("[[layer]]", "missing: a scene needs at least one [[layer]] (front to back), one of them emitting")
    built, gaps = [], []
    for i, raw in enumerate(layers):
        where = f"[[layer]] {i + 1}"
        spec = r.table(where, raw, LAYER)
        if spec["gap"] is None and i < len(layers) - 1:
            r.fail(where, "missing required key 'gap' (the distance to the next layer behind; or gap_mm, gap_um)")
        if spec["gap"] is not None and i == len(layers) - 1:
            r.fail(where, "'gap': the last layer has nothing behind it; remove the key")
        if spec["gap"] is not None:
            gaps.append(spec["gap"])
        pattern = r.typed(f"{where} pattern", spec["pattern"], PATTERNS)
        material = None if spec["material"] is None else r.typed(f"{where} material", spec["material"], MATERIALS)
        surface = None if spec["surface"] is None else r.typed(f"{where} surface", spec["surface"], SURFACES,
                                                                 base=base)
        try:
            built.append(Layer(pattern, material, emitter=spec["emitter"], surface=surface))
        except ValueError as err:
            r.fail(where, str(err))
    if (window["size"] is None) != (window["dx"] is None):
        r.fail("[window]", "give both 'size' and 'dx' (or neither, for the planner to choose)")
    if window["size"] is None and tuple(window["center"]) != (0.0, 0.0):
        r.fail("[window]", "'center' places a window: give 'size' and 'dx' with it")
    win = None if window["size"] is None else Window(window["size"], window["dx"], periodic=window["periodic"],
                                                     center=window["center"])
    try:
        eye = Eye(**eye_args)
        return Scene(built, gaps, eye, viewer["distance"], wavelengths=light["wavelengths"],
                     coherence=light["coherence"], realizations=light["realizations"], window=win,
                     band=window["band"], view_angle=viewer["view_angle"],
                     route=None if options["route"] == "auto" else options["route"], method=options["method"],
                     line_filter=LineFilter() if options["line_filter"] else None, rtol=options["rtol"])
    except ValueError as err:
        r.fail("scene", str(err))


MAX_SCENE_BYTES = 1 << 20
"""A scene file is a few kB; anything over 1 MiB is not one (and is not read)."""


def bounded_read(path: Path, limit: int) -> bytes:
    """The bytes of the regular file ``path``, refused (``ValueError``) before reading when it is not a regular
    file (a FIFO would block, ``/dev/zero`` never ends) or holds more than ``limit`` bytes."""
    import os
    import stat

    info = os.stat(path)
    if not stat.S_ISREG(info.st_mode):
        raise ValueError("not a regular file")
    if info.st_size > limit:
        raise ValueError(f"{info.st_size} bytes, more than the {limit} a scene file may hold")
    with open(path, "rb") as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"more than the {limit} bytes a scene file may hold")
    return data


def load_scene(path) -> Scene:
    """A :class:`~wavemoire.Scene` from a TOML file (module docstring); ``SceneFileError`` (a ``ValueError``) names
    the key of any problem, before any work."""
    path = Path(path)
    try:
        text = bounded_read(path, MAX_SCENE_BYTES).decode("utf-8")
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise SceneFileError(f"{path}: cannot be read: {err}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneFileError(f"{path}: not valid TOML: {err}") from None
    return _scene_from(data, str(path), path.parent)


def default_scene_text() -> str:
    """The default scene file (shipped with the package)."""
    return resources.files("wavemoire.scenes").joinpath(DEFAULT_SCENE).read_text(encoding="utf-8")


def default_scene() -> Scene:
    """The paper's OLED (162 x 174 µm PenTile, green) under ITO (138 x 70 µm, 50 nm film, n = 1.9), 0.5 mm apart,
    seen from 0.3 m through a 3 mm pupil (``wavemoire/scenes/default.toml``)."""
    return _scene_from(tomllib.loads(default_scene_text()), "default scene")


def _surface_dict(surface) -> dict:
    """A layer's surface in brief (its mesh's size and extent, its analytic shape), not its arrays."""
    v = np.asarray(surface.vertices, float)
    return {"type": "Surface", "vertices": int(v.shape[0]), "faces": int(surface.topology.faces.shape[0]),
            "bounds": [v.min(axis=0).tolist(), v.max(axis=0).tolist()],
            "shape": None if surface.shape is None else _module_dict(surface.shape)}


def _plain(value):
    from ..retina.surface import Surface

    if isinstance(value, Surface):
        return _surface_dict(value)
    if isinstance(value, eqx.Module) or (dataclasses.is_dataclass(value) and not isinstance(value, type)):
        return _module_dict(value)  # a Surface's PanelShape too
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if value is None or isinstance(value, bool | int | float | str):
        return value
    a = np.asarray(value)
    if np.iscomplexobj(a):
        return [_plain(a.real), _plain(a.imag)] if a.ndim == 0 else {"real": a.real.tolist(), "imag": a.imag.tolist()}
    return a.tolist()


def _module_dict(module) -> dict:
    out = {"type": type(module).__name__}
    for f in dataclasses.fields(module):
        if f.name in ("nominal", "plan", "closed_form"):
            continue
        out[f.name] = _plain(getattr(module, f.name))
    return out


def scene_dict(scene: Scene) -> dict:
    """The scene in SI units as plain JSON-ready values (every constructor parameter, defaults included)."""
    return _module_dict(scene)
