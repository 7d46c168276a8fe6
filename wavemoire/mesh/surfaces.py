"""Triangulated surfaces with UV coordinates (host-side set-up with numpy and trimesh).

Every builder returns a :class:`trimesh.Trimesh` whose ``visual.uv`` holds per-vertex texture coordinates in
metres of the unrolled surface (so a texture defined in UV metres keeps its physical pitch on a curved panel). The
surfaces face +z (their outward normals have ``n_z > 0``), centred on the z axis at ``z = 0`` for the apex.
"""

from __future__ import annotations

import numbers
import os
from pathlib import Path

import numpy as np
import trimesh

from .. import _memory
from .._checks import DEGENERATE_TOLERANCE, positive_int
from .._types import Number

__all__ = ["grid_surface", "flat_rectangle", "cylindrical_cap", "spherical_cap", "curved_panel", "load_mesh",
           "face_arrays"]


def _check_counts(fn, nx, ny):
    for name, value in (("nx", nx), ("ny", ny)):
        positive_int(fn, name, value)


def _number(fn, name, value):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(value):
        raise ValueError(f"{fn}: {name} must be a finite number (m); got {value!r}")
    return float(value)


def _check_size(fn, **sizes):
    for name, value in sizes.items():
        if not _number(fn, name, value) > 0:
            raise ValueError(f"{fn}: {name} must be finite and > 0 (m); got {value!r}")


def grid_surface(xy_to_xyz, width: Number, height: Number, nx: int, ny: int, uv=None) -> trimesh.Trimesh:
    """Triangulate ``(x, y) -> (x, y, z)`` over ``[-w/2, w/2] x [-h/2, h/2]`` with ``nx x ny`` cells, 2 triangles each.

    ``uv`` maps the parameter grid to texture metres (default: the parameters themselves).
    """
    xs = np.linspace(-width / 2, width / 2, nx + 1)
    ys = np.linspace(-height / 2, height / 2, ny + 1)
    px, py = np.meshgrid(xs, ys)
    vertices = np.stack(xy_to_xyz(px.ravel(), py.ravel()), axis=-1)
    texture = np.stack(uv(px.ravel(), py.ravel()) if uv else (px.ravel(), py.ravel()), axis=-1)
    idx = np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    mesh = trimesh.Trimesh(vertices, faces, process=False, visual=trimesh.visual.TextureVisuals(uv=texture))
    if np.any(mesh.face_normals[:, 2] < 0):  # counter-clockwise seen from +z: normals face the viewer
        mesh.invert()
    return mesh


def flat_rectangle(width: Number, height: Number, nx: int = 1, ny: int = 1, z: Number = 0.0) -> trimesh.Trimesh:
    """A ``width x height`` rectangle (m) in the plane ``z``, ``2 nx ny`` triangles."""
    _check_counts("flat_rectangle", nx, ny)
    _check_size("flat_rectangle", width=width, height=height)
    _number("flat_rectangle", "z", z)
    return grid_surface(lambda x, y: (x, y, np.full_like(x, z)), width, height, nx, ny)


def cylindrical_cap(width: Number, height: Number, radius: Number, nx: int = 8, ny: int = 1) -> trimesh.Trimesh:
    """A patch of a cylinder of ``radius`` (m, axis along y, convex towards +z): arc length ``width`` across x."""
    _check_counts("cylindrical_cap", nx, ny)
    _check_size("cylindrical_cap", width=width, height=height, radius=radius)
    if width / radius >= np.pi:
        raise ValueError("cylindrical_cap: width must be < π radius (a cap, not more than half the cylinder)")

    def xyz(s, y):
        phi = s / radius
        return radius * np.sin(phi), y, radius * (np.cos(phi) - 1)

    return grid_surface(xyz, width, height, nx, ny)


def spherical_cap(diameter: Number, radius: Number, n: int = 8) -> trimesh.Trimesh:
    """A square patch (``diameter`` across, m) of a sphere of ``radius`` (convex towards +z), ``2 n²`` triangles."""
    _check_counts("spherical_cap", n, n)
    _check_size("spherical_cap", diameter=diameter, radius=radius)
    if diameter / np.sqrt(2) >= radius:
        raise ValueError("spherical_cap: diameter must be < sqrt(2) radius (the patch must fit on the sphere)")
    return grid_surface(lambda x, y: (x, y, np.sqrt(radius**2 - x**2 - y**2) - radius), diameter, diameter, n, n)


def curved_panel(width: Number, height: Number, sag: Number, nx: int = 8, ny: int = 1) -> trimesh.Trimesh:
    """A gently curved display panel: ``z = -sag (2x/width)²`` (m), bent about y, UVs in unrolled metres. The mesh's
    ``metadata["wavemoire_shape"]`` holds its analytic :class:`~wavemoire.mesh.panel.PanelShape` (the exact surface
    the panel-wide lattice route traces rays to; :class:`~wavemoire.Surface` keeps it)."""
    _check_counts("curved_panel", nx, ny)
    _check_size("curved_panel", width=width, height=height)
    _number("curved_panel", "sag", sag)
    k = 4 * sag / width**2

    def arc(x):  # arc length of z = -k x² from 0 to x
        return 0.5 * (x * np.sqrt(1 + 4 * k**2 * x**2) + np.arcsinh(2 * k * x) / (2 * k)) if k else x

    mesh = grid_surface(lambda x, y: (x, y, -k * x**2), width, height, nx, ny, uv=lambda x, y: (arc(x), y))
    from .panel import PanelShape

    mesh.metadata["wavemoire_shape"] = PanelShape(float(width), float(height), float(sag))  # the panel route's
    return mesh


MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
MESH_READ_FACTOR = 16
"""Bytes of memory per byte of a mesh file while trimesh parses it (a bound: text parsed into float64 arrays and
their copies); a file whose parse cannot fit is refused before it is opened."""


def load_mesh(path: str | os.PathLike) -> trimesh.Trimesh:
    """Load an OBJ / PLY / STL / OFF / glTF file as one triangle mesh; UVs are kept when present.

    Refuses (``ValueError``) a missing file, an unknown suffix, a file trimesh cannot parse, one without triangles
    and one whose faces index vertices that do not exist.
    """
    fn = "load_mesh"
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{fn}: no such file: {str(p)!r}")
    if p.suffix.lower() not in MESH_SUFFIXES:
        raise ValueError(f"{fn}: unknown mesh format {p.suffix!r}; use one of {', '.join(MESH_SUFFIXES)}")
    size = p.stat().st_size
    _memory.require_memory(fn, MESH_READ_FACTOR * size, f"reading {str(p)!r} ({size} bytes)")
    try:
        mesh = trimesh.load(p, force="mesh", process=False)
    except Exception as err:  # trimesh raises many types (ValueError, IndexError, KeyError, struct.error, ...)
        raise ValueError(f"{fn}: cannot read {str(p)!r} as a {p.suffix[1:].upper()} mesh: "
                         f"{type(err).__name__}: {err}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{fn}: {str(p)!r} holds no triangle mesh")
    _check_faces(fn, mesh)
    return mesh


def _check_faces(fn: str, mesh: trimesh.Trimesh) -> None:
    faces = np.asarray(mesh.faces)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"{fn}: faces must be triangles (F, 3); got shape {faces.shape}")
    n = len(mesh.vertices)
    if faces.size and (faces.min() < 0 or faces.max() >= n):
        raise ValueError(f"{fn}: face indices must lie in [0, {n - 1}] ({n} vertices); got "
                         f"[{int(faces.min())}, {int(faces.max())}]")


def face_arrays(mesh: trimesh.Trimesh, *, drop_degenerate: bool = False, min_area: Number = 0.0):
    """Per-face vertex positions ``(F, 3, 3)`` and UVs ``(F, 3, 2)`` (or ``None``) of a triangle mesh, metres.

    Degenerate faces (area <= ``min_area`` m², or vertices collinear to rounding) are refused, or dropped with ``drop_degenerate=True``; the number
    dropped is returned as the third element.
    """
    if not isinstance(mesh, trimesh.Trimesh):
        raise ValueError(f"face_arrays: mesh must be a trimesh.Trimesh (e.g. from load_mesh or flat_rectangle); got "
                         f"{type(mesh).__name__}")
    if not (isinstance(min_area, int | float) and not isinstance(min_area, bool) and min_area >= 0):
        raise ValueError(f"face_arrays: min_area must be a number >= 0 (m²); got {min_area!r}")
    _check_faces("face_arrays", mesh)
    faces = np.asarray(mesh.faces)
    verts = np.asarray(mesh.vertices, float)[faces]
    if not np.all(np.isfinite(verts)):
        raise ValueError("face_arrays: mesh vertices must be finite (m)")
    area = np.linalg.norm(np.cross(verts[:, 1] - verts[:, 0], verts[:, 2] - verts[:, 0]), axis=-1) / 2
    edges = verts[:, [1, 2, 2]] - verts[:, [0, 0, 1]]
    longest = np.max(np.sum(edges**2, axis=-1), axis=-1)
    # Degenerate relative to the edge lengths (collinear vertices at any scale), as the kernels judge it.
    bad = (area <= min_area) | (2 * area <= DEGENERATE_TOLERANCE * np.finfo(float).eps * longest)
    if np.any(bad) and not drop_degenerate:
        raise ValueError(f"face_arrays: {int(bad.sum())} faces have zero area or collinear vertices (first: face "
                         f"{int(np.argmax(bad))}); pass drop_degenerate=True to drop them")
    uv = getattr(mesh.visual, "uv", None)
    uv = None if uv is None else np.asarray(uv, float)[faces]
    keep = ~bad
    return verts[keep], (None if uv is None else uv[keep]), int(bad.sum())
