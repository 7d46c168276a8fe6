"""Periodic patterns of display layers as analytic unit cells on lattices: line gratings, PenTile OLED subpixels,
RGB-stripe pixels, ITO electrode meshes and metal-mesh lines.

A pattern is a fill fraction ``p(x) ∈ [0, 1]`` (where the material is, or where light comes from) that repeats on a
lattice ``x + m a1 + n a2``. Its Fourier series ``p(x) = Σ_G c_G exp(i2π G·x)`` runs over the reciprocal lattice
``G = m b1 + n b2`` (``b_i · a_j = δ_ij``) with exact coefficients ``c_G = (1/|cell|) Σ_polygons ∫ exp(-i2π G·r) dr``
(each polygon split into triangles, :func:`~wavemoire.triangle_spectrum`); rotation by ``angle`` (radians,
counter-clockwise from +x) rotates the lattice and the shapes; ``offset`` (m) translates the pattern
(``c_G exp(-i2π G·offset)``). Pitch, angle and offset are traced leaves: the coefficients and harmonic frequencies
are smooth functions of them (they are differentiated and optimised).

Two uses:

* :meth:`Pattern.fourier` gives the series as a :class:`~wavemoire.FourierTexture` (to lie on a ``Surface`` through
  its UVs), every harmonic up to a frequency;
* :meth:`Pattern.rasterize` synthesises ``p`` on a centred grid from its harmonics below a band limit (smoothly
  tapered at it), so that no harmonic above the grid's Nyquist is folded back: point sampling and area coverage of
  sharp shapes alias (``~5e-3`` and ``~1e-4`` of DC in false low-frequency content on an OLED lattice), the
  band-limited synthesis does not (to rounding). It is a matrix product ``E_y diag(c) E_x`` of 1D exponentials: smooth,
  jittable and differentiable in the pattern's parameters.
"""

from __future__ import annotations

import copy
import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks, _memory
from .._grid import coords
from .._numerics import expi, safe_sqrt, sinc, taper
from .._types import Array, Float, Param, PitchLike, PointLike, Shape2
from ..facets.texture import FourierTexture
from ..facets.triangle import _triangle_core

__all__ = ["Pattern", "Lines", "PenTile", "ITOMesh", "MetalMesh", "RGBStripe", "COLOURS"]

COLOURS = ("red", "green", "blue")


def _rotation(angle):
    c, s = jnp.cos(angle), jnp.sin(angle)
    return jnp.stack([jnp.stack([c, -s]), jnp.stack([s, c])])


@functools.partial(jax.jit, static_argnames=("kind", "cells", "rotated"))
def _lattice(pitch, angle, *, kind: str, cells: int = 1, rotated: bool = True):
    """Lattice vectors as columns (m): ``"rect"`` ``diag(cells px, cells py)``, ``"diamond"`` the centred lattice
    ``(px/2, ±py/2)``, rotated by ``angle`` (``rotated``). One compiled program a kind and dtype: run eagerly (a
    pattern's constructor, host-side set-up), its dozen operations would each compile one."""
    pitch = jnp.broadcast_to(pitch, (2,))  # a line grating's one pitch: square
    px, py = cells * pitch[0], cells * pitch[1]
    z = 0 * px
    if kind == "rect":
        a = jnp.stack([jnp.stack([px, z]), jnp.stack([z, py])]).T
    else:
        a = jnp.stack([jnp.stack([px / 2, py / 2]), jnp.stack([px / 2, -py / 2])]).T
    return _rotation(angle) @ a if rotated else a


@functools.partial(jax.jit, static_argnames="channel")
def _series(pattern, orders, channel):
    """:meth:`Pattern.coefficients` of a pattern without its nominal lattice (:func:`_unfixed`): one compiled
    program a kind of pattern, its channels and the orders' shape."""
    return pattern._series(orders, channel)


def _unfixed(pattern):
    """``pattern`` without its nominal lattice (a static field, which would make every pattern's values a program of
    their own); the series does not read it."""
    out = copy.copy(pattern)
    object.__setattr__(out, "nominal", ())
    return out


def _polygon_triangles(polygon):
    """A convex polygon ``(k, 2)`` as ``k - 2`` fan triangles ``(k - 2, 3, 2)`` (static vertex count)."""
    k = polygon.shape[0]
    return jnp.stack([jnp.stack([polygon[0], polygon[i], polygon[i + 1]]) for i in range(1, k - 1)])


def _box(centre, size):
    """An axis-aligned rectangle ``size = (sx, sy)`` around ``centre`` as a polygon (4, 2) in (x, y)."""
    hx, hy = size[0] / 2, size[1] / 2
    cx, cy = centre[0], centre[1]
    return jnp.stack([jnp.stack([cx - hx, cy - hy]), jnp.stack([cx + hx, cy - hy]), jnp.stack([cx + hx, cy + hy]),
                      jnp.stack([cx - hx, cy + hy])])


ORDER_BYTES = 64
"""Host bytes per candidate harmonic order while the orders below a band are listed (the index grids, the
frequencies and their norms)."""


def _orders_memory(pattern, max_frequency: float, count: int) -> None:
    """Refuse a band whose harmonic orders cannot even be listed, before numpy allocates them."""
    _memory.require_memory(type(pattern).__name__, ORDER_BYTES * float(count),
                           f"listing the {count:.3g} harmonic orders below {max_frequency * 1e-3:.4g} cycles/mm",
                           "lower the band (Scene band=, band_per_mm in a scene file's [window])")


class Pattern(eqx.Module):
    """A periodic fill fraction on a lattice (see the module docstring). Subclasses define the lattice and the cell."""

    def lattice(self) -> Float[Array, "2 2"]:
        """Lattice vectors as columns ``[a1 a2]`` (m), rotated."""
        raise NotImplementedError

    def polygons(self, channel: str | None = None) -> list:
        """The unit cell's filled polygons (each ``(k, 2)`` in (x, y) metres, before rotation and offset)."""
        raise NotImplementedError

    def _orders(self, max_frequency: float) -> np.ndarray:
        """Static ``(K, 2)`` integer orders ``(m, n)`` of every harmonic possibly below ``max_frequency``, from the
        lattice the pattern had when it was made (``nominal``: under jit or grad the parameters are traced, and the
        set of harmonics must not depend on them; the taper keeps the result smooth near the band edge)."""
        a = np.asarray(self.nominal, float).reshape(2, 2)
        b = np.linalg.inv(a).T  # reciprocal vectors as columns
        # |G| <= F holds only if |m| <= F |a1| and |n| <= F |a2| (since m = G·a1).
        mmax = [int(math.ceil(max_frequency * np.linalg.norm(a[:, i]) * 1.05)) + 1 for i in range(2)]
        _orders_memory(self, max_frequency, (2 * mmax[0] + 1) * (2 * mmax[1] + 1))
        m, n = np.meshgrid(np.arange(-mmax[0], mmax[0] + 1), np.arange(-mmax[1], mmax[1] + 1), indexing="ij")
        orders = np.stack([m.ravel(), n.ravel()], axis=-1)
        g = orders @ b.T
        return orders[np.linalg.norm(g, axis=-1) <= max_frequency * 1.05]

    def _nominal(self) -> tuple:
        """The concrete lattice (flattened) at construction, for ``nominal``."""
        a = _checks.concrete(self.lattice())
        if a is None:
            raise ValueError(f"{type(self).__name__}: build patterns from concrete values (outside jit), then "
                             f"trace them: the harmonics kept are fixed by the pattern's lattice when it is made")
        return tuple(float(x) for x in np.asarray(a).ravel())

    def harmonics(self, max_frequency: float, channel: str | None = None):
        """``(frequencies (K, 2) (fx, fy) cycles/m, coefficients (K,) complex)`` of every harmonic with
        ``|G| <= max_frequency`` (up to 5 % more; taper them with :func:`taper` where a hard cut matters)."""
        fn = type(self).__name__
        if not (isinstance(max_frequency, int | float) and 0 < max_frequency < math.inf):
            raise ValueError(f"{fn}: max_frequency must be a finite number > 0 (cycles/m); got {max_frequency!r}")
        return self.coefficients(_checks.as_array(self._orders(max_frequency), self.offset.dtype), channel)

    def coefficients(self, orders, channel: str | None = None):
        """``(G (K, 2) cycles/m, c_G (K,) complex)`` at integer orders ``(K, 2)`` of the lattice vectors (a float
        array of whole numbers, static or traced: the moiré closed form asks for orders that move with the
        parameters)."""
        orders = _checks.finite(f"{type(self).__name__}.coefficients", "orders", orders, None, unit="lattice orders")
        return _series(_unfixed(self), orders, channel)

    def _series(self, orders, channel):
        """:meth:`coefficients` of checked orders (traced, in :func:`_series`)."""
        a = self.lattice()
        g = orders @ self.reciprocal().T  # (K, 2) rotated reciprocal lattice
        rot = _rotation(self.rotation_angle())
        area = jnp.abs(jnp.linalg.det(a))
        # ∫_polygon exp(-i2π G·R r) dr = ∫ exp(-i2π (Rᵀ G)·r) dr: evaluate the unrotated shapes at Rᵀ G.
        g_local = g @ rot
        total = 0
        for polygon in self.polygons(channel):
            # The triangles' kernel without triangle_spectrum's checks: its vertices and frequencies are the
            # pattern's own values (checked by its constructor and, traced, by the scene's limits) and finite orders,
            # and each check of a traced value costs its trace a walk of the Python stack (_checks.require_all).
            tri = _polygon_triangles(polygon)[:, None]  # (t, 1, 3, 2)
            rd = jnp.result_type(tri, g_local)
            spec = _triangle_core(tri.astype(rd), g_local[None, :, 0].astype(rd), g_local[None, :, 1].astype(rd))
            total = total + jnp.sum(spec, axis=0)  # (t, K) summed
        phase = expi(-2 * jnp.pi * (g @ self.offset_vector()), total.dtype)
        return g, total * phase / area

    #: Which lattice axes carry harmonics (a line grating's second axis has only order 0).
    active_axes = (True, True)

    def rotation_angle(self) -> Float[Array, ""]:
        return self.angle

    def offset_vector(self) -> Float[Array, "2"]:
        return jnp.asarray(self.offset)

    def fourier(self, max_frequency: float, channel: str | None = None) -> FourierTexture:
        """The Fourier series up to ``max_frequency`` (cycles/m) as a texture over UV metres ``(u, v) = (x, y)``."""
        g, c = self.harmonics(max_frequency, channel)
        return FourierTexture(c, g)

    def band_limited(self, band: float, *, scale: Param = 1.0, channel: str | None = None):
        """The harmonics of ``p(x / scale)`` tapered to ``band`` (cycles/m): ``(G / scale, c_G taper(|G| / scale))``,
        what :meth:`rasterize` synthesises (the orders from the concrete scale; a traced one keeps a superset, the
        taper zeroing the extra)."""
        s = jnp.asarray(scale)
        g, c = self.harmonics(self._band_frequency(band, s), channel)
        return _tapered(g, c, s, band)

    @staticmethod
    def _band_frequency(band: float, scale) -> float:
        s_value = _checks.concrete(scale)
        return band * (float(np.max(s_value)) if s_value is not None else 1.0)

    def band_orders(self, band: float, *, scale: Param = 1.0) -> np.ndarray:
        """The static integer orders ``(K, 2)`` (of the lattice vectors ``a1``, ``a2``) of the harmonics
        :meth:`band_limited` returns, in the same order."""
        return self._orders(self._band_frequency(band, jnp.asarray(scale)))

    def reciprocal(self) -> Float[Array, "2 2"]:
        """Reciprocal lattice vectors as columns ``[b1 b2]`` (cycles/m): harmonic ``(m, n)`` is at ``m b1 + n b2``."""
        a = self.lattice()  # inv(a).T of the 2 x 2 in closed form (jnp.linalg.inv: an LU call in every program)
        det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
        return jnp.stack([jnp.stack([a[1, 1], -a[1, 0]]), jnp.stack([-a[0, 1], a[0, 0]])]) / det

    def covering(self, pitch) -> "Pattern":
        """This pattern with its set of harmonics (fixed when it was made, ``nominal``) widened to cover its lattice
        at every pitch up to ``pitch`` (concrete, the pitch's shape): for sweeps and optimisation that move the pitch
        above the value the pattern was built with (a larger cell puts more harmonics below the band). The
        parameters are unchanged."""
        p = np.maximum(np.asarray(_checks.concrete(self.pitch), float), np.asarray(pitch, float))
        probe = eqx.tree_at(lambda q: (q.pitch, q.angle), self, (jnp.asarray(p, self.pitch.dtype),
                                                                 jnp.zeros_like(self.angle)))
        out = copy.copy(self)
        object.__setattr__(out, "nominal", probe._nominal())  # the order filter is rotation invariant
        return out

    @_checks.renamed("Pattern.rasterize", origin="center")
    def rasterize(
        self,
        shape: Shape2,
        dx: PitchLike,
        *,
        band: float | None = None,
        scale: Param = 1.0,
        channel: str | None = None,
        center: PointLike = (0.0, 0.0),
    ) -> Float[Array, "ny nx"]:
        """The fill fraction on a centred ``shape`` grid of pitch ``dx`` (m), band-limited.

        Args:
            band: highest harmonic frequency kept (cycles/m); default the grid's Nyquist ``1/(2 dx)``. Harmonics are
                tapered smoothly from ``0.8 band`` to ``band``.
            scale: the pattern seen magnified by ``scale`` (``p(x / scale)``): how a rear layer appears, projected
                towards the eye, on a front plane (traced).
            channel: for multi-colour patterns, one colour's subpixels only.
            center: the position ``(y, x)`` (m) of the centre sample ``(ny//2, nx//2)``: a tile of a larger grid.
        """
        fn = f"{type(self).__name__}.rasterize"
        ny, nx = _checks.shape2(fn, shape)
        rd = self.offset.dtype
        d = _checks.pitch(fn, dx, rd)
        nyquist = float(np.min(0.5 / np.asarray(_checks.concrete(d))))
        band = nyquist if band is None else band
        if not (isinstance(band, int | float) and 0 < band <= nyquist * (1 + 1e-12)):
            raise ValueError(f"{fn}: band must be a number in (0, {nyquist:.4g}] cycles/m (the grid's Nyquist); "
                             f"got {band!r}")
        s = _checks.positive(fn, "scale", scale, rd, unit="1")
        g, c = self.band_limited(band, scale=s, channel=channel)
        k = g.shape[0]
        _memory.require_memory(fn, float(k) * (ny + nx) * 16 + float(ny) * nx * 16, f"{k} harmonics on a {ny}x{nx} "
                               f"grid")
        return _synthesis(g, c, _checks.pair(fn, "center", center, rd), d, (ny, nx))


@jax.jit
def _tapered(g, c, scale, band):
    """:meth:`Pattern.band_limited`'s harmonics of ``p(x / scale)`` tapered to ``band`` (one compiled program)."""
    g = g / scale
    return g, c * taper(safe_sqrt(jnp.sum(g**2, axis=-1)), band)  # |G| = 0 at DC: a safe gradient


@functools.partial(jax.jit, static_argnames="shape")
def _synthesis(g, c, center, d, shape):
    """:meth:`Pattern.rasterize`'s sum of harmonics ``(g, c)`` on the centred grid of ``shape`` and pitch ``d``
    around ``center``: ``E_y diag(c) E_x`` (one compiled program a shape)."""
    y, x = center[0] + coords(shape[0], d[0]), center[1] + coords(shape[1], d[1])
    ey = expi(2 * jnp.pi * g[:, 1][:, None] * y[None, :], c.dtype)  # (K, ny)
    ex = expi(2 * jnp.pi * g[:, 0][:, None] * x[None, :], c.dtype)  # (K, nx)
    return jnp.real((ey * c[:, None]).T @ ex)


def concrete_reciprocal(pattern: Pattern) -> np.ndarray:
    """A concrete pattern's reciprocal lattice vectors (columns, cycles/m) as a numpy array, for host-side set-up:
    the inverse taken by numpy (``jnp.linalg.inv`` eagerly compiles a dozen small programs for each new pattern; its
    lattice's few operations are those its constructor ran already)."""
    return np.linalg.inv(np.asarray(pattern.lattice(), float)).T


def _real_param(fn, name, value, rd, positive=True, unit="m"):
    return (_checks.positive if positive else _checks.finite)(fn, name, value, rd, unit)


class Lines(Pattern):
    """A line grating: stripes of width ``duty · pitch``; at ``angle = 0`` they run along y (grating vector along x).

    Attributes: pitch (m), angle (rad), offset (m, along the grating vector), duty (fraction of the period filled).
    """

    pitch: Float[Array, ""]
    angle: Float[Array, ""]
    offset: Float[Array, ""]
    duty: Float[Array, ""]
    nominal: tuple = eqx.field(static=True)

    def __init__(self, pitch: Param, angle: Param = 0.0, offset: Param = 0.0, duty: Param = 0.5):
        fn = "Lines"
        rd = jnp.result_type(float)
        self.pitch = _checks.scalar(fn, "pitch", _real_param(fn, "pitch", pitch, rd))
        self.angle = _checks.scalar(fn, "angle", _real_param(fn, "angle", angle, rd, positive=False, unit="rad"))
        self.offset = _checks.scalar(fn, "offset", _real_param(fn, "offset", offset, rd, positive=False))
        d = _checks.scalar(fn, "duty", _real_param(fn, "duty", duty, rd, unit="1"))
        self.duty = _checks.require(d, lambda v=_checks.host(d): v <= 1,
                                    f"{fn}: duty must lie in (0, 1]; got {_checks.describe(d)}")
        self.nominal = self._nominal()

    def lattice(self):
        # Columns: the grating vector's direction (cos, sin) and its normal, times the pitch.
        return _lattice(self.pitch, self.angle, kind="rect")

    def _orders(self, max_frequency: float) -> np.ndarray:
        p = float(np.hypot(self.nominal[0], self.nominal[2]))  # |a1|, the pitch the pattern was made with
        _orders_memory(self, max_frequency, 2 * math.ceil(max_frequency * p * 1.05) + 1)
        m = np.arange(-int(math.ceil(max_frequency * p * 1.05)), int(math.ceil(max_frequency * p * 1.05)) + 1)
        return np.stack([m, np.zeros_like(m)], axis=-1)

    def _series(self, orders, channel):
        m = orders[:, 0]
        direction = jnp.stack([jnp.cos(self.angle), jnp.sin(self.angle)])
        g = (m / self.pitch)[:, None] * direction[None, :]
        c = (self.duty * sinc(m * self.duty)).astype(jnp.result_type(self.pitch.dtype, jnp.complex64))
        return g, c * expi(-2 * jnp.pi * m * self.offset / self.pitch, c.dtype)

    active_axes = (True, False)

    def offset_vector(self):
        return jnp.stack([jnp.cos(self.angle), jnp.sin(self.angle)]) * self.offset


class _Subpixels(Pattern):
    """A pixel pattern of red, green and blue subpixel boxes on a rectangular lattice (:class:`PenTile`,
    :class:`RGBStripe`): their fields, checks and lattice."""

    pitch: Float[Array, "2"]
    angle: Float[Array, ""]
    offset: Float[Array, "2"]
    red: Float[Array, "2"]
    green: Float[Array, "2"]
    blue: Float[Array, "2"]
    channels: tuple[str, ...] = eqx.field(static=True)
    nominal: tuple = eqx.field(static=True)

    def _subpixels(self, fn, pitch, angle, offset, channels, boxes, room, words):
        """Set the fields (from ``__init__``): each subpixel's box at most ``room`` ``(x, y)`` times the pitch
        (``words`` says so in the refusal), or neighbouring subpixels overlap."""
        rd = jnp.result_type(float)
        self.pitch = _checks.pitch(fn, pitch, rd, name="pitch")
        self.angle = _real_param(fn, "angle", angle, rd, positive=False, unit="rad")
        self.offset = _checks.pair(fn, "offset", offset, rd)
        for name, size in boxes.items():
            box = _checks.pitch(fn, size, rd, name=name)
            box = _checks.require(box, lambda b=_checks.host(box), p=_checks.host(self.pitch):
                                  (b <= p * np.asarray(room, b.dtype) * (1 + 1e-9)).all(),
                                  f"{fn}: {name} (a subpixel's box) must be {words} {_checks.describe(self.pitch)} "
                                  f"(m), or neighbouring subpixels overlap; got {_checks.describe(box)}")
            setattr(self, name, box)
        self.channels = _colours(fn, channels)
        self.nominal = self._nominal()

    def _rectangular(self, cells: int = 1):
        """The rectangular lattice of ``cells x cells`` pixels of the pitch, rotated by the angle."""
        return _lattice(self.pitch, self.angle, kind="rect", cells=cells)


class PenTile(_Subpixels):
    """An RGBG PenTile OLED: green subpixels on the rectangular lattice of the logical pitch ``(px, py)``, red and
    blue alternating on the checkerboard sub-lattice (vectors ``(2 px, 0)`` and ``(px, py)``). The period is
    ``2 px x 2 py`` (4 greens, 2 reds, 2 blues), or ``px x py`` when only green is on.

    Attributes: pitch ``(px, py)`` (m), angle (rad), offset ``(x, y)`` (m), channels (static: which colours emit),
    green, red, blue: subpixel box sizes ``(sx, sy)`` (m).
    """

    def __init__(self, pitch: PitchLike = (162e-6, 174e-6), angle: Param = 0.0, offset: PointLike = (0.0, 0.0),
                 channels: tuple[str, ...] = ("green",), *, green: PitchLike = (40e-6, 40e-6),
                 red: PitchLike = (50e-6, 50e-6), blue: PitchLike = (60e-6, 60e-6)):
        self._subpixels("PenTile", pitch, angle, offset, channels, {"red": red, "green": green, "blue": blue},
                        (1.0, 1.0), "no larger than the pitch along either axis")

    @property
    def _cells(self) -> int:
        """Logical pixels per period and axis: 1 when only green is on (greens alone repeat at the logical pitch),
        else 2 (the RGBG period)."""
        return 1 if self.channels == ("green",) else 2

    def lattice(self):
        # One RGBG period holds 2 x 2 logical pixels: 4 greens, 2 reds, 2 blues; rotated by the angle.
        return self._rectangular(self._cells)

    def polygons(self, channel=None):
        # In the period [0, 2 px) x [0, 2 py): greens at the logical lattice (px, py), reds at (px/2, py/2) on the
        # checkerboard lattice (2 px, 0), (px, py), blues on the same lattice shifted by (px, 0).
        px, py = self.pitch[0], self.pitch[1]
        greens = [(0, 0), (1, 0), (0, 1), (1, 1)] if self._cells == 2 else [(0, 0)]
        at = {"green": greens, "red": [(0.5, 0.5), (1.5, 1.5)], "blue": [(1.5, 0.5), (0.5, 1.5)]}
        size = {"green": self.green, "red": self.red, "blue": self.blue}
        return [_box(jnp.stack([i * px, j * py]), size[colour])
                for colour in (self.channels if channel is None else (channel,)) for i, j in at[colour]]


class ITOMesh(Pattern):
    """Transparent ITO electrodes of a touch panel: a film with gaps of width ``gap`` around each cell.

    ``kind="rect"``: rectangles ``(px - gap) x (py - gap)`` on the rectangular lattice ``(px, py)``. ``kind="diamond"``:
    rhombi with diagonals ``px`` and ``py`` on the centred lattice ``(px/2, ±py/2)`` (the usual diamond pattern),
    each shrunk so its edges sit ``gap/2`` inside. Attributes: pitch ``(px, py)`` (m), angle (rad), offset (m), gap
    (m), kind (static).
    """

    pitch: Float[Array, "2"]
    angle: Float[Array, ""]
    offset: Float[Array, "2"]
    gap: Float[Array, ""]
    kind: str = eqx.field(static=True)
    nominal: tuple = eqx.field(static=True)

    def __init__(self, pitch: PitchLike = (138e-6, 70e-6), angle: Param = 0.0, offset: PointLike = (0.0, 0.0),
                 kind: str = "rect", *, gap: Param = 20e-6):
        fn = "ITOMesh"
        rd = jnp.result_type(float)
        self.pitch = _checks.pitch(fn, pitch, rd, name="pitch")
        self.angle = _real_param(fn, "angle", angle, rd, positive=False, unit="rad")
        self.offset = _checks.pair(fn, "offset", offset, rd)
        self.kind = _checks.method(fn, "kind", kind, ("rect", "diamond"))
        g = _real_param(fn, "gap", gap, rd)
        self.gap = _checks.require(g, lambda v=_checks.host(g), p=_checks.host(self.pitch): v < p.min(),
                                   f"{fn}: gap must be smaller than the pitch; got {_checks.describe(g)}")
        self.nominal = self._nominal()

    def lattice(self):
        return _lattice(self.pitch, self.angle, kind=self.kind)

    def polygons(self, channel=None):
        px, py, g = self.pitch[0], self.pitch[1], self.gap
        z = 0 * px
        if self.kind == "rect":
            return [_box(jnp.stack([z, z]), jnp.stack([px - g, py - g]))]
        # Rhombus |x|/(px/2) + |y|/(py/2) <= 1 moved inwards by g/2 along each edge's normal.
        shrink = 1 - (g / 2) * jnp.sqrt((2 / px) ** 2 + (2 / py) ** 2)
        hx, hy = px / 2 * shrink, py / 2 * shrink
        return [jnp.stack([jnp.stack([hx, z]), jnp.stack([z, hy]), jnp.stack([-hx, z]), jnp.stack([z, -hy])])]


class MetalMesh(Pattern):
    """Opaque metal-mesh electrodes of a touch sensor: thin lines of width ``linewidth`` (a few µm) on a lattice.

    ``kind="square"``: lines along x and y, ``pitch = (px, py)`` apart. ``kind="diamond"``: lines along the edges of
    rhombi with diagonals ``px`` and ``py`` (the lattice ``(px/2, ±py/2)``, as :class:`ITOMesh`'s diamond). The fill
    (where the metal is) is the union of two line families: along lattice axis ``j`` the stripes of width
    ``linewidth`` fill the fraction ``f_j = linewidth |a_k| / |cell|`` of the perpendicular spacing, so the
    coefficients are exact, ``c(m, n) = A_m δ_n0 + δ_m0 B_n - A_m B_n`` with ``A_m = f_1 sinc(m f_1)``,
    ``B_n = f_2 sinc(n f_2)`` (one line of each family through the origin). As a :class:`~wavemoire.Layer` without a
    material the lines are opaque. Attributes: pitch ``(px, py)`` (m), angle (rad), offset (m), linewidth (m), kind
    (static).
    """

    pitch: Float[Array, "2"]
    angle: Float[Array, ""]
    offset: Float[Array, "2"]
    linewidth: Float[Array, ""]
    kind: str = eqx.field(static=True)
    nominal: tuple = eqx.field(static=True)

    def __init__(self, pitch: PitchLike = (100e-6, 100e-6), angle: Param = 0.0, offset: PointLike = (0.0, 0.0),
                 linewidth: Param = 5e-6, kind: str = "square"):
        fn = "MetalMesh"
        rd = jnp.result_type(float)
        self.pitch = _checks.pitch(fn, pitch, rd, name="pitch")
        self.angle = _real_param(fn, "angle", angle, rd, positive=False, unit="rad")
        self.offset = _checks.pair(fn, "offset", offset, rd)
        self.kind = _checks.method(fn, "kind", kind, ("square", "diamond"))
        w = _checks.scalar(fn, "linewidth", _real_param(fn, "linewidth", linewidth, rd))
        self.linewidth = _checks.require(w, lambda f=_checks.host(self._fractions(w)): (f < 1).all(),
                                         f"{fn}: linewidth must be narrower than the lines' spacing (the metal would "
                                         f"cover the cell); got {_checks.describe(w)} for pitch "
                                         f"{_checks.describe(self.pitch)}")
        self.nominal = self._nominal()

    @property
    def _kind(self) -> str:
        return "rect" if self.kind == "square" else "diamond"

    def _fractions(self, linewidth):
        """``(f_1, f_2)``: the fraction of each lattice coordinate's period that the lines along the other axis
        fill (the perpendicular spacing of the lines along ``a_2`` is ``|cell| / |a_2|``)."""
        return _line_fractions(self.pitch, linewidth, kind=self._kind)

    def lattice(self):
        return _lattice(self.pitch, self.angle, kind=self._kind)

    def _series(self, orders, channel):
        g = orders @ self.reciprocal().T
        f = self._fractions(self.linewidth)
        m, n = orders[:, 0], orders[:, 1]
        cd = jnp.result_type(self.pitch.dtype, jnp.complex64)
        a_m, b_n = f[0] * sinc(m * f[0]), f[1] * sinc(n * f[1])
        c = (a_m * (n == 0) + b_n * (m == 0) - a_m * b_n).astype(cd)
        return g, c * expi(-2 * jnp.pi * (g @ self.offset_vector()), cd)


@functools.partial(jax.jit, static_argnames="kind")
def _line_fractions(pitch, linewidth, *, kind):
    """:meth:`MetalMesh._fractions` (one program, the constructor's check runs it eagerly)."""
    a = _lattice(pitch, 0.0, kind=kind, rotated=False)
    area = jnp.abs(a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0])
    return linewidth * jnp.stack([jnp.linalg.norm(a[:, 1]), jnp.linalg.norm(a[:, 0])]) / area


class RGBStripe(_Subpixels):
    """An RGB-stripe pixel (LCD-type panels): red, green and blue subpixel boxes side by side along x in each pixel
    of the rectangular lattice ``pitch = (px, py)``, centred at ``-px/3``, ``0`` and ``+px/3`` (the black matrix
    between them). Attributes: pitch (m), angle (rad), offset (m), channels (static: which colours emit), red,
    green, blue: subpixel box sizes ``(sx, sy)`` (m), each at most ``(px/3, py)``.
    """

    def __init__(self, pitch: PitchLike = (150e-6, 150e-6), angle: Param = 0.0, offset: PointLike = (0.0, 0.0),
                 channels: tuple[str, ...] = COLOURS, *, red: PitchLike = (40e-6, 130e-6),
                 green: PitchLike = (40e-6, 130e-6), blue: PitchLike = (40e-6, 130e-6)):
        self._subpixels("RGBStripe", pitch, angle, offset, channels, {"red": red, "green": green, "blue": blue},
                        (1 / 3, 1.0), "at most a third of the pitch along x and the pitch along y")

    def lattice(self):
        return self._rectangular()

    def polygons(self, channel=None):
        px = self.pitch[0]
        at = {"red": -1 / 3, "green": 0.0, "blue": 1 / 3}
        size = {"red": self.red, "green": self.green, "blue": self.blue}
        return [_box(jnp.stack([at[colour] * px, 0 * px]), size[colour])
                for colour in (self.channels if channel is None else (channel,))]


def _colours(fn, channels) -> tuple[str, ...]:
    """The colour channels a multi-colour pattern emits: distinct names among ``COLOURS``."""
    if isinstance(channels, str):
        channels = (channels,)
    if not isinstance(channels, list | tuple) or not channels or any(c not in COLOURS for c in channels) or \
            len(set(channels)) != len(channels):
        raise ValueError(f"{fn}: channels must be distinct names among {list(COLOURS)}; got {channels!r}")
    return tuple(channels)
