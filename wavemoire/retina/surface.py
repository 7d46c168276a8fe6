"""``Surface``: one textured triangle mesh as the pipeline's surface object (an equinox pytree).

Vertex positions, UVs, the texture and the amplitude are traced leaves (they are differentiated and swept); the face
indices and the shared-edge tables the line-defect filter needs are static (host-side topology, from trimesh's face
adjacency: folds and flat shared edges alike).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import trimesh

from .. import _checks
from .._numerics import complex_dtype, real_dtype
from .._types import AmplitudeLike, Array, ArrayLike, Float, Inexact, Real
from ..facets.texture import FourierTexture, SampledTexture
from ..mesh.surfaces import face_arrays

__all__ = ["Surface", "Topology"]


class Topology:
    """Static, hashable mesh topology: faces ``(F, 3)`` and, per face, which of its edges are shared.

    Edge ``k`` of a face joins its vertices ``k`` and ``(k + 1) % 3``. ``shared[f, k]`` is True when another face has
    that edge too (from trimesh's face adjacency), whatever the dihedral angle.
    """

    def __init__(self, faces: np.ndarray, shared: np.ndarray):
        self.faces = np.asarray(faces, np.int64)
        self.shared = np.asarray(shared, bool)
        self.faces.setflags(write=False)
        self.shared.setflags(write=False)
        self._key = (self.faces.shape, self.faces.tobytes(), self.shared.tobytes())

    def __hash__(self) -> int:
        return hash(self._key)

    def __eq__(self, other) -> bool:
        return isinstance(other, Topology) and self._key == other._key

    @property
    def n_shared(self) -> int:
        """Number of shared edges (each counted once)."""
        return int(self.shared.sum()) // 2

    @classmethod
    def from_faces(cls, faces: np.ndarray, n_vertices: int) -> Topology:
        """The shared edges from trimesh's face adjacency (pairs of faces with an edge in common)."""
        faces = np.asarray(faces, np.int64)
        mesh = trimesh.Trimesh(np.zeros((n_vertices, 3)), faces, process=False, validate=False)
        common = {tuple(sorted(e)) for e in np.asarray(mesh.face_adjacency_edges).reshape(-1, 2).tolist()}
        shared = np.array([[tuple(sorted((int(face[k]), int(face[(k + 1) % 3])))) in common for k in range(3)]
                           for face in faces], bool).reshape(faces.shape)
        return cls(faces, shared)


class Surface(eqx.Module):
    """A textured triangle mesh near the plane z = 0, facing +z (its outward normals have ``n_z > 0``).

    Attributes:
        vertices: ``(V, 3)`` positions in metres (traced).
        uv: ``(V, 2)`` texture coordinates in metres of the unrolled surface, or ``None`` (untextured).
        texture: a :class:`~wavemoire.FourierTexture` or :class:`~wavemoire.SampledTexture` over UV, or ``None``
            (uniform).
        amplitude: complex amplitude, one for all faces or ``(F,)``.
        topology: the static faces and shared-edge table (:class:`Topology`).
        shape: the analytic surface the mesh was built from, where it has one (a
            :class:`~wavemoire.mesh.panel.PanelShape` from :func:`~wavemoire.curved_panel`; static), else ``None``.
            The panel-wide lattice route traces rays to it; the mesh's vertices are what the other routes render.
    """

    vertices: Float[Array, "V 3"]
    uv: Float[Array, "V 2"] | None
    texture: FourierTexture | SampledTexture | None
    amplitude: Inexact[Array, "*a"]
    topology: Topology = eqx.field(static=True)
    shape: object = eqx.field(static=True)

    def __init__(
        self,
        vertices: Real[ArrayLike, "V 3"],
        faces: Real[ArrayLike, "F 3"],
        *,
        uv: Real[ArrayLike, "V 2"] | None = None,
        texture: FourierTexture | SampledTexture | None = None,
        amplitude: AmplitudeLike = 1.0,
        topology: Topology | None = None,
        shape: object = None,
    ):
        fn = "Surface"
        v = _checks.real(fn, "vertices", vertices, real_dtype(vertices))
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3:
            raise ValueError(f"{fn}: vertices must have shape (V, 3) with V >= 3 (metres); got {v.shape}")
        v = _checks.require(v, lambda: jnp.isfinite(v), f"{fn}: vertices must be finite (metres)")
        f = np.asarray(faces)
        if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 1 or not np.issubdtype(f.dtype, np.integer):
            raise ValueError(f"{fn}: faces must be an int array (F, 3) of vertex indices; got {f.dtype} {f.shape}")
        if f.min() < 0 or f.max() >= v.shape[0]:
            raise ValueError(f"{fn}: face indices must lie in [0, {v.shape[0] - 1}]; got [{f.min()}, {f.max()}]")
        if texture is not None:
            if not isinstance(texture, FourierTexture | SampledTexture):
                raise ValueError(f"{fn}: texture must be a FourierTexture, a SampledTexture or None; got "
                                 f"{type(texture).__name__}")
            if uv is None:
                raise ValueError(f"{fn}: a texture needs the vertices' uv coordinates (V, 2) in metres (the mesh has "
                                 f"none: give uv=, or build the mesh with wavemoire.mesh, whose surfaces carry UVs)")
        if uv is not None:
            uv = _checks.real(fn, "uv", uv, v.dtype)
            if uv.shape != (v.shape[0], 2):
                raise ValueError(f"{fn}: uv must have shape ({v.shape[0]}, 2) (one per vertex, metres); got "
                                 f"{uv.shape}")
            uv = _checks.require(uv, lambda: jnp.isfinite(uv), f"{fn}: uv must be finite (metres)")
        a = _checks.amplitude(fn, "amplitude", amplitude, complex_dtype(v, amplitude))
        if a.shape not in ((), (f.shape[0],)):
            raise ValueError(f"{fn}: amplitude must be a scalar or one per face ({f.shape[0]},); got {a.shape}")
        self.vertices = v
        self.uv = uv
        self.texture = texture
        self.amplitude = a
        self.topology = topology if topology is not None else Topology.from_faces(f, v.shape[0])
        if topology is not None and not np.array_equal(topology.faces, f):
            raise ValueError(f"{fn}: topology.faces must equal faces")
        from ..mesh.panel import PanelShape

        if shape is not None and not isinstance(shape, PanelShape):
            raise ValueError(f"{fn}: shape must be None or a PanelShape; got {type(shape).__name__}")
        self.shape = shape

    @classmethod
    def from_mesh(
        cls,
        mesh: trimesh.Trimesh,
        *,
        texture: FourierTexture | SampledTexture | None = None,
        amplitude: AmplitudeLike = 1.0,
    ) -> Surface:
        """A surface from any trimesh (its ``visual.uv`` are the UVs, in metres): ``wavemoire.mesh`` surfaces or
        :func:`~wavemoire.load_mesh`. Degenerate faces are refused (see :func:`~wavemoire.face_arrays`)."""
        fn = "Surface.from_mesh"
        if not isinstance(mesh, trimesh.Trimesh):
            raise ValueError(f"{fn}: mesh must be a trimesh.Trimesh; got {type(mesh).__name__}")
        face_arrays(mesh)  # refuses degenerate faces and bad indices
        uv = getattr(mesh.visual, "uv", None)
        if texture is not None and uv is None:
            raise ValueError(f"{fn}: a texture needs UVs, and this mesh has none (mesh.visual.uv is missing); build "
                             f"it with wavemoire.mesh (flat_rectangle, cylindrical_cap, ...) or give it UVs")
        return cls(np.asarray(mesh.vertices, float), np.asarray(mesh.faces), uv=None if uv is None else
                   np.asarray(uv, float), texture=texture, amplitude=amplitude,
                   shape=mesh.metadata.get("wavemoire_shape"))

    @property
    def faces(self) -> np.ndarray:
        """Face indices ``(F, 3)`` (static)."""
        return self.topology.faces

    def face_vertices(self) -> Float[Array, "F 3 3"]:
        """Per-face vertex positions ``(F, 3, 3)``."""
        return self.vertices[self.faces]

    def face_uv(self) -> Float[Array, "F 3 2"] | None:
        """Per-face UVs ``(F, 3, 2)``, or ``None``."""
        return None if self.uv is None else self.uv[self.faces]

    def face_amplitude(self) -> Inexact[Array, " F"]:
        """Per-face amplitude ``(F,)``."""
        return jnp.broadcast_to(self.amplitude, (self.faces.shape[0],))

    def bounding_sphere(self) -> tuple[Float[Array, "3"], Float[Array, ""]]:
        """Centre (the vertices' mean) and radius (m) of a sphere holding every vertex."""
        c = jnp.mean(self.vertices, axis=0)
        return c, jnp.sqrt(jnp.max(jnp.sum((self.vertices - c[None]) ** 2, axis=-1)))
