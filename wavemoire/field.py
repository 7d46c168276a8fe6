"""``Field``: a sampled complex field with its grid, wavelength and frame, passed between pipeline stages.

The kernels stay array-level (``asm(u, dx, wavelength, z)`` and so on); a ``Field`` carries what they need besides
the samples, so that stages compose without re-stating pitches, and it records what the samples leave out:

* ``path`` (m): the optical path whose plane-wave carrier ``exp(i2π path/λ)`` is *not* in ``values``. Kernels
  leave the carrier out (a global phase no intensity sees, whose derivative swamps float32 tangents), and each
  stage adds its distance to ``path``; :meth:`Field.physical` puts it back when an absolute phase is wanted.
* ``frame`` (static): ``"plane"``, the field on a plane (up to the carrier), or ``"eye"``, the field with the
  converging phase ``exp(-iπ|x|²/(λR))`` towards an eye lens centre at distance ``radius`` removed (the frame in
  which each point's light heads for the pupil and the eye's object-side chirp cancels, docs/eye.md).
* ``center`` (m): the position ``(y, x)`` of the centre sample ``(ny//2, nx//2)``, for tiles of a larger field.

A ``Field`` is an equinox pytree: ``values``, ``dx``, ``wavelength``, ``center``, ``path`` and ``radius`` are
traced leaves (jit, vmap and grad see through it), ``frame`` is static.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from . import _checks
from ._grid import coords, separable, to_rank
from ._numerics import carrier_factor, expi, real_dtype
from ._types import Array, Complex, FieldLike, Float, Param, PitchLike, PointLike, Real, ArrayLike
from .propagation.fresnel import fresnel
from .propagation.transfer import asm, fresnel_transfer
from .propagation.zoom import fresnel_zoom

__all__ = ["Field", "FRAMES", "PROPAGATORS"]

FRAMES = ("plane", "eye")
PROPAGATORS = ("asm", "fresnel_transfer", "fresnel", "fresnel_zoom")


class Field(eqx.Module):
    """A sampled complex field ``(..., ny, nx)`` on a centred grid.

    Attributes:
        values: complex samples ``(..., ny, nx)``; leading axes are batch axes.
        dx: the sample pitch ``(dy, dx)`` in metres, ``(2,)`` or batch-shaped ``(..., 2)`` (a single-FFT transform's output
            pitch depends on the wavelength).
        wavelength: metres, scalar or batch-shaped.
        center: ``(y, x)`` in metres of the centre sample.
        path: metres of optical path whose carrier ``exp(i2π path/λ)`` the values leave out.
        radius: for the ``"eye"`` frame, the distance (m) to the eye lens centre of the removed converging phase;
            ``None`` in the ``"plane"`` frame.
        frame: ``"plane"`` or ``"eye"`` (static).
    """

    values: Complex[Array, "... ny nx"]
    dx: Float[Array, "*p 2"]
    wavelength: Float[Array, "*w"]
    center: Float[Array, "2"]
    path: Float[Array, "*z"]
    radius: Float[Array, "*r"] | None
    frame: str = eqx.field(static=True)

    @_checks.renamed("Field", pitch="dx", origin="center")
    def __init__(
        self,
        values: FieldLike,
        dx: PitchLike | Real[ArrayLike, "... 2"],
        wavelength: Param,
        *,
        center: PointLike = (0.0, 0.0),
        path: Param = 0.0,
        radius: Param | None = None,
        frame: str = "plane",
    ):
        fn = "Field"
        u = _checks.field(fn, values, name="values")
        rd = real_dtype(u)
        p = _checks.real(fn, "dx", dx, rd)
        if p.ndim == 0:
            p = jnp.stack([p, p])
        if p.shape[-1:] != (2,):
            raise ValueError(f"{fn}: dx must be a scalar, (dy, dx) or a batch (..., 2) in metres; got shape "
                             f"{p.shape}")
        self.values = u
        self.dx = _checks.positive(fn, "dx", p, rd)
        self.wavelength = _checks.positive(fn, "wavelength", wavelength, rd)
        self.center = _checks.pair(fn, "center", center, rd)
        self.path = _checks.finite(fn, "path", path, rd)
        self.frame = _checks.method(fn, "frame", frame, FRAMES)
        if (frame == "eye") != (radius is not None):
            raise ValueError(f"{fn}: radius (m) is given exactly for the 'eye' frame (the distance to the eye lens "
                             f"centre); got frame {frame!r} and radius {radius!r}")
        self.radius = None if radius is None else _checks.positive(fn, "radius", radius, rd)
        _checks.broadcast(fn, values=u.shape[:-2], dx=self.dx.shape[:-1], wavelength=self.wavelength.shape,
                          path=self.path.shape, **({} if radius is None else {"radius": self.radius.shape}))

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape ``(ny, nx)``."""
        return tuple(self.values.shape[-2:])

    @property
    def intensity(self) -> Float[Array, "... ny nx"]:
        """``|values|²`` (the carrier and the frame's phase do not change it)."""
        return jnp.real(self.values) ** 2 + jnp.imag(self.values) ** 2

    def power(self) -> Float[Array, "..."]:
        """``Σ |u|² dy dx`` over the window (units of |u|² m²)."""
        area = self.dx[..., 0] * self.dx[..., 1]
        return jnp.sum(self.intensity, axis=(-2, -1)) * area

    def coords(self) -> tuple[Float[Array, "*p ny"], Float[Array, "*p nx"]]:
        """Sample positions ``(y, x)`` in metres (with the centre), each ``(..., n)`` with the pitch's batch axes."""
        ny, nx = self.shape
        one = jnp.ones((), self.dx.dtype)
        y = self.center[0] + coords(ny, one) * self.dx[..., 0:1]
        x = self.center[1] + coords(nx, one) * self.dx[..., 1:2]
        return y, x

    def physical(self) -> Complex[Array, "... ny nx"]:
        """The field on its plane with the carrier ``exp(i2π path/λ)`` and the frame's phase put back.

        In float32 the carrier's phase is only good to about ``1e-7 path/λ`` cycles (0.06 cycles at 0.3 m and
        500 nm); intensities never need it."""
        u = self.values
        nb = u.ndim - 2
        c = carrier_factor(self.path / self.wavelength, u.dtype)
        u = u * to_rank(c, nb)[..., None, None]
        if self.frame == "eye":
            y, x = self.coords()
            lr = to_rank(self.wavelength * self.radius, nb)[..., None]
            y, x = to_rank(y, nb, 1), to_rank(x, nb, 1)
            u = separable(u, expi(-jnp.pi * y**2 / lr, u.dtype), expi(-jnp.pi * x**2 / lr, u.dtype))
        return u

    def replace(self, **changes) -> Field:
        """A copy with some attributes replaced (validated like the constructor)."""
        kw = dict(center=self.center, path=self.path, radius=self.radius, frame=self.frame)
        args = dict(values=self.values, dx=self.dx, wavelength=self.wavelength)
        for k, v in changes.items():
            (args if k in args else kw)[k] = v
        return Field(args["values"], args["dx"], args["wavelength"], **kw)

    def propagate(
        self,
        z: Param,
        *,
        method: str = "asm",
        **options,
    ) -> Field:
        """The field after free-space propagation over ``z`` (m), by one of the kernels in ``PROPAGATORS``.

        ``"asm"`` and ``"fresnel_transfer"`` keep the grid; ``"fresnel"`` (single FFT) gives the pitch
        ``λ|z|/(N dx)``; ``"fresnel_zoom"`` needs ``dx_out`` (and takes ``shape_out``, ``center``). ``options`` go to the
        kernel (``bandlimit``, ``periodic``, ``check``, ...). The carrier stays out: ``path`` grows by ``z``.
        """
        fn = "Field.propagate"
        _checks.method(fn, "method", method, PROPAGATORS)
        if self.frame != "plane":
            raise ValueError(f"{fn}: only 'plane'-frame fields propagate here; this one is in the {self.frame!r} frame "
                             f"(Field.physical() gives its plane field)")
        if "carrier" in options:
            raise ValueError(f"{fn}: the carrier is tracked in Field.path; do not pass carrier=")
        rd = self.dx.dtype
        z = _checks.finite(fn, "z", z, rd)
        d = self._scalar_dx(fn, method)
        path = self.path + z
        if method in ("asm", "fresnel_transfer"):
            kernel = asm if method == "asm" else fresnel_transfer
            return self.replace(values=kernel(self.values, d, self.wavelength, z, **options), path=path)
        values = self.on_axis(fn, method)
        if method == "fresnel":
            u, dz = fresnel(values, d, self.wavelength, z, **options)  # d is (2,), so dz is (..., 2)
            return self.replace(values=u, dx=dz, path=path)
        if "dx_out" not in options:
            raise ValueError(f"{fn}: method 'fresnel_zoom' needs dx_out (m)")
        u = fresnel_zoom(values, d, self.wavelength, z, **options)
        return self.replace(values=u, dx=options["dx_out"], path=path, center=options.get("center", (0.0, 0.0)))

    def _scalar_dx(self, fn: str, method: str):
        """The pitch as the kernels take it: ``(dy, dx)``; a batch of pitches is refused (vmap instead)."""
        if self.dx.ndim != 1:
            raise ValueError(f"{fn}: method {method!r} needs one pitch (2,) for the whole batch; got shape "
                             f"{self.dx.shape} (vmap over the batch instead)")
        return self.dx

    def on_axis(self, fn: str, what: str) -> Complex[Array, "... ny nx"]:
        """The values, refusing a window off the optical axis for transforms that assume a centred window (the
        single-FFT and chirp-z transforms, the eye); a traced center is checked at run time."""
        return _checks.require(self.values, lambda: jnp.all(self.center == 0),
                               f"{fn}: {what} needs a window centred on the axis (center (0, 0)); got center "
                               f"{_checks.describe(self.center)}")
