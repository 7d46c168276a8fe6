"""The panel-wide lattice route: the eye-visible moiré of a whole curved panel from the layers' lattice coefficients
with the local geometry (no panel-sized field).

A flat periodic stack sends the eye plane waves whose intensity's moiré components are given in closed form
(:mod:`wavemoire.moire.spectrum`). A curved panel seen from one eye is, near each point ``P`` of its front layer, such
a stack seen along the chief ray through ``P``: at the local viewing angle ``(θ, φ)`` between that ray and the
panel's normal, the local distance ``|E - P|``, the gaps along the local normal, the eye's one focus. Component ``m``
(the layers' lattice orders ``m_l``) of the retinal intensity is then, over the whole panel,

``I(u) / Ī - 1 = 2 Re Σ_m a_m(u) exp(i2π Σ_l G_l(m_l)·s_l(u))``

at front-layer UV ``u`` (the closed form lists one of each pair ``±m``; the moiré filter's raised cosine of the
local frequency, as :func:`~wavemoire.moire_image`'s, is in ``a_m``). ``s_l(u)`` is where the ray from the eye lens
centre through ``u`` meets layer ``l`` (its UV on that layer, so the phase is the layers' lattice phases mapped
through their surfaces and the eye's perspective, exactly), and ``a_m`` the local closed-form coefficient with the
part of its phase that the exact map already holds divided out: the local model puts layer ``l`` at the foot
``Q_l`` of the normal from ``P``, so ``a_m(P) = Î_m(P) exp(i2π Σ_l G_l(m_l)·(s_l(Q_l) - s_l(P)))`` (``Î_m(P)`` the
closed form's coefficient of the local flat stack at zero offset from ``P`` and ``Q_l``). What is left in ``a_m``
varies slowly over the panel (the gap's transfer at the local angle, the local defocus, the pupil's soft edge), so
it is computed on a grid of nodes (:data:`NODE_SPACING` apart) and interpolated by cubic splines; the phases are
evaluated at every output sample. docs/panel.md has the measured errors.

The result (:class:`PanelMoire`): the moiré image over the panel's UV (its ``pitch``, 0.1 mm by default), the local
visibility ``V`` at the nodes (the closed form's CSF-weighted visibility of the local stack), the worst spot, and
the error figures: the closed form's own truncation estimate and the interpolation's, measured at the centres of
node cells against the closed form evaluated there.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks
from .._numerics import expi, taper
from ..layers.patterns import concrete_reciprocal
from .spectrum import lattice_spectrum
from .visibility import _pooled, _weights

__all__ = ["PanelMoire", "render_panel", "panel_geometry", "node_grid", "NODE_SPACING", "PANEL_PITCH"]

NODE_SPACING = 8e-3
"""Front-layer UV distance (m) between the nodes where the local closed form is evaluated (the interpolation error
it gives is measured and reported with every result: ``PanelMoire.interpolation_error``)."""
PANEL_PITCH = 1e-4
"""The coarsest pitch (m, front-layer UV) of the panel's moiré image by default; finer where the moiré filter's cutoff
needs it (the image's Nyquist frequency at or above it; the default stack's limit, 2.9 cycles/mm, is below 0.1 mm's
5 cycles/mm)."""
ROW_BLOCK = 64
"""Output rows evaluated at once (bounds the memory: components x rows x columns complex)."""
KEEP = 1e-4
"""Components are kept where their largest coefficient over the panel reaches this fraction of the strongest's."""


@dataclass(frozen=True)
class PanelGeometry:
    """The local view of front-layer UV points ``(..., 2)`` (all float64, the front layer's frame, SI):
    ``distance`` ``|E - P|``, ``view_angle`` ``(θ, φ)`` of the eye about the local normal, ``gaps`` along the
    normal between the feet of the normal on successive layers, and per layer the UV ``feet`` of the normal and
    ``hits`` of the chief ray (``(N, ..., 2)``; layer 0's are the points themselves)."""

    distance: np.ndarray
    view_angle: np.ndarray
    gaps: np.ndarray
    feet: np.ndarray
    hits: np.ndarray


def panel_geometry(shape, eye, depths, uv) -> PanelGeometry:
    """The :class:`PanelGeometry` of UV points ``uv`` ``(..., 2)`` on the front layer of a panel of ``shape``
    (:class:`~wavemoire.mesh.panel.PanelShape`) whose layers lie ``depths`` (m, from the front, ``(N,)``) behind it
    along z, seen from the eye lens centre ``eye`` ``(3,)``."""
    uv = np.asarray(uv, float)
    p = shape.point(uv[..., 0], uv[..., 1])
    e_u, e_v, n = shape.frame(p)
    to_eye = np.asarray(eye, float) - p
    distance = np.linalg.norm(to_eye, axis=-1)
    d = to_eye / distance[..., None]
    cos_t = np.clip(np.sum(d * n, axis=-1), -1.0, 1.0)
    theta = np.arccos(cos_t)
    phi = np.arctan2(np.sum(d * e_v, axis=-1), np.sum(d * e_u, axis=-1))
    phi = np.where(theta > 0, phi, 0.0)
    feet, along = [uv], [np.zeros_like(distance)]
    for depth in depths[1:]:
        q = shape.intersect(p, -n, depth)
        feet.append(shape.uv(q))
        along.append(np.linalg.norm(q - p, axis=-1))
    gaps = np.diff(np.stack(along, axis=-1), axis=-1)
    return PanelGeometry(np.asarray(distance), np.stack([theta, phi], axis=-1), gaps, np.stack(feet),
                         _hits(shape, eye, depths, uv, p))


def _hits(shape, eye, depths, uv, points=None):
    """``(N, ..., 2)``: the UV on each layer of the chief ray from ``eye`` through the front-layer UV ``uv`` (the
    front layer's are ``uv`` itself; ``points`` its 3-D points, if already made)."""
    uv = np.asarray(uv, float)
    p = shape.point(uv[..., 0], uv[..., 1]) if points is None else points
    eye = np.asarray(eye, float)
    return np.stack([uv] + [shape.uv(shape.intersect(eye, p - eye, depth)) for depth in depths[1:]])


@dataclass(frozen=True)
class PanelMoire:
    """The moiré of a whole panel (lattice route). All SI; UV in metres on the front layer.

    Attributes:
        image: ``(ny, nx)`` the eye-visible moiré ``I_low / Ī - 1`` (green, or the lit channels summed) at the UV
            ``(v_i, u_j)`` of :meth:`coordinates`, float32.
        pitch: the image's sample pitch (m); ``center`` the UV of its centre sample ``(v, u)``.
        visibility: ``(Ny, Nx)`` the local visibility ``V`` at the nodes (the closed form's, Barten's CSF), with
            ``visibility_error`` its estimated truncation error; ``node_uv`` ``(Ny, Nx, 2)`` the nodes' UV ``(u, v)``.
        worst: ``{"uv", "visibility", "error", "view_angle", "distance"}`` of the node with the largest ``V``.
        components: ``(C, 2N)`` the lattice orders of the components in the image.
        interpolation_error: the relative L2 error of the interpolated coefficients at the node cells' centres
            against the closed form evaluated there (the image's error from the node spacing).
        closed_form_error: the closed form's truncation estimate of the components, relative (L2) to them.
        seconds: wall time; ``computed`` / ``skipped``: what was and was not done.
    """

    image: np.ndarray
    pitch: float
    center: tuple[float, float]
    visibility: np.ndarray
    visibility_error: np.ndarray
    node_uv: np.ndarray
    worst: dict
    components: np.ndarray
    interpolation_error: float
    closed_form_error: float
    seconds: float
    computed: tuple[str, ...]
    skipped: tuple[str, ...]

    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """The image's sample UV ``(v (ny,), u (nx,))`` (m)."""
        ny, nx = self.image.shape
        return (self.center[0] + (np.arange(ny) - ny // 2) * self.pitch,
                self.center[1] + (np.arange(nx) - nx // 2) * self.pitch)

    def summary(self) -> dict:
        """JSON-ready figures (no arrays)."""
        return {"route": "lattice (panel)", "image_shape": list(self.image.shape), "pitch": self.pitch,
                "nodes": list(self.visibility.shape), "components": int(len(self.components)),
                "worst": self.worst, "visibility_max": float(self.visibility.max()),
                "visibility_mean": float(self.visibility.mean()), "interpolation_error": self.interpolation_error,
                "closed_form_error": self.closed_form_error, "seconds": self.seconds,
                "computed": list(self.computed), "skipped": list(self.skipped)}


@eqx.filter_jit
def _local(local, distance, view_angle, gaps):
    """The closed form of the local flat stack at each node: components and their finer level, frequencies, orders,
    and ``(V, error)``; one node after another (``lax.map``)."""

    def one(values):
        L, angle, g = values
        s = eqx.tree_at(lambda s: (s.distance, s.view_angle, s.gaps), local, (L, angle, g))
        spec = lattice_spectrum(s, fn="render_panel")
        _, w = _weights(s, spec.frequency, "barten", 100.0, 10.0)
        v = _pooled(spec.component, spec.moire, w, 2.0)
        err = jnp.abs(v - _pooled(spec.finer, spec.moire, w, 2.0))
        return spec.component, spec.finer, spec.frequency, spec.orders, v, err

    return jax.lax.map(one, (distance, view_angle, gaps), batch_size=1)  # a larger batch: no faster, more memory


NODE_CHUNK = 32
"""Nodes evaluated by one call of the compiled closed form (the last chunk padded): one compilation whatever the
node count, and the host keeps only each node's slots below the filter's cutoff (a node's full closed form holds
about 19,000 slots for the default stack: 1.5 MB, 1.9 GB over the whole panel's 1,247 nodes)."""


@dataclass(frozen=True)
class _Nodes:
    """The closed form at each node, its slots below the cutoff only: per node ``(component, finer, frequency,
    orders)`` arrays of its live slots, and ``(V, error)`` ``(P,)``."""

    slots: list
    visibility: np.ndarray
    error: np.ndarray


def _node_values(local, geometry: PanelGeometry, rd, cutoff: float) -> _Nodes:
    distance = np.reshape(geometry.distance, (-1,))
    angle = np.reshape(geometry.view_angle, (-1, 2))
    gaps = np.reshape(geometry.gaps, (len(distance), -1))
    slots, vis, err = [], [], []
    for start in range(0, len(distance), NODE_CHUNK):
        take = np.minimum(np.arange(start, start + NODE_CHUNK), len(distance) - 1)  # padded with the last node
        out = [np.asarray(x) for x in _local(local, jnp.asarray(distance[take], rd), jnp.asarray(angle[take], rd),
                                              jnp.asarray(gaps[take], rd))]
        comp, finer, freq, orders = out[:4]
        for p in range(min(NODE_CHUNK, len(distance) - start)):
            f = np.hypot(freq[p, :, 0], freq[p, :, 1])
            live = (f < cutoff) & np.any(np.rint(orders[p]) != 0, axis=-1)  # all the filter passes but the mean
            slots.append((comp[p, live], finer[p, live], freq[p, live], np.rint(orders[p, live]).astype(int)))
        n = min(NODE_CHUNK, len(distance) - start)
        vis.append(out[4][:n])
        err.append(out[5][:n])
    return _Nodes(slots, np.concatenate(vis), np.concatenate(err))


def node_grid(box, spacing: float) -> tuple[tuple[int, int], float]:
    """The nodes ``(Ny, Nx)`` (at least 4 a side, for the cubic splines) over the UV box ``(v0, v1, u0, u1)`` (m) at
    most ``spacing`` (m) apart, and their largest spacing."""
    extent = (box[1] - box[0], box[3] - box[2])
    nodes = tuple(int(max(4, math.ceil(e / spacing - 1e-9) + 1)) for e in extent)
    return nodes, float(max(e / (n - 1) for e, n in zip(extent, nodes)))


def _spline(nodes, points):
    """The natural cubic spline's interpolation matrix ``(len(points), len(nodes))`` on a uniform node axis."""
    from scipy.interpolate import CubicSpline

    if len(nodes) < 4:  # too few for a cubic: linear
        eye = np.eye(len(nodes))
        return np.stack([np.interp(points, nodes, eye[j]) for j in range(len(nodes))], axis=-1)
    return CubicSpline(nodes, np.eye(len(nodes)), axis=0, bc_type="natural")(points)


def _coefficients(nodes: _Nodes, geometry, keys, recips, cutoff):
    """The slowly varying coefficients ``a_m`` ``(C, P)`` of the components ``keys`` at the points of ``geometry``
    from their closed-form values (module docstring): the raised-cosine moiré filter of the local frequency (as
    :func:`~wavemoire.moire_image`'s) applied, the phase of the normal's feet against the ray's hits divided out.
    Also the finer level's, for the error figure."""
    n_points = len(nodes.slots)
    index = {k: j for j, k in enumerate(keys)}
    a = np.zeros((len(keys), n_points), complex)
    b = np.zeros_like(a)
    n_layers = len(recips)
    feet = geometry.feet.reshape(n_layers, n_points, 2)
    hits = geometry.hits.reshape(n_layers, n_points, 2)
    for p, (comp, finer, freq, orders) in enumerate(nodes.slots):
        weight = np.asarray(taper(np.hypot(freq[:, 0], freq[:, 1]), cutoff))  # moire_image's filter
        for slot, key in enumerate(map(tuple, orders)):
            j = index.get(key)
            if j is None:
                continue
            m = orders[slot].reshape(n_layers, 2)
            shift = sum(recips[l] @ m[l] @ (feet[l, p] - hits[l, p]) for l in range(1, n_layers))
            rot = np.exp(2j * np.pi * shift)
            a[j, p] += weight[slot] * comp[slot] * rot
            b[j, p] += weight[slot] * finer[slot] * rot
    return a, b


def _component_keys(nodes: _Nodes):
    """The components in the image: slots below the filter's cutoff (all but the mean) at some node whose largest
    coefficient reaches ``KEEP`` of the strongest's, by their lattice orders."""
    best = {}
    for comp, _, _, orders in nodes.slots:
        for key, mag in zip(map(tuple, orders), np.abs(comp)):
            best[key] = max(best.get(key, 0.0), mag)
    top = max(best.values(), default=0.0)
    return sorted((k for k in best if best[k] >= KEEP * top and best[k] > 0), key=lambda k: -best[k])


@eqx.filter_jit
def _image_rows(wy, wx, a, fractions, orders):
    """``2 Re Σ_c a_c(u) exp(i2π Σ_l m_cl·f_l(u))`` over a block of rows: ``a`` ``(C, Ny, Nx)`` at the nodes,
    ``wy`` ``(rows, Ny)`` and ``wx`` ``(nx, Nx)`` the splines, ``fractions`` ``(N, rows, nx, 2)`` each layer's
    fractional lattice coordinates (cycles, in ``[0, 1)``: the phases stay small in float32), ``orders``
    ``(C, N, 2)``."""
    coef = jnp.einsum("ry,cyx,nx->crn", wy, a, wx)
    phase = jnp.einsum("cld,lrnd->crn", orders, fractions)
    return 2 * jnp.sum(jnp.real(coef * expi(2 * jnp.pi * phase, coef.dtype)), axis=0)


def render_panel(scene, *, spacing: float | None = None, cutoff: float | None = None,
                 progress: bool = True) -> PanelMoire:
    """The moiré of a whole curved panel by the lattice route (module docstring).

    Args:
        scene: a :class:`~wavemoire.Scene` with ``route="lattice"`` whose layers lie on one
            :func:`~wavemoire.curved_panel` (each layer's ``surface``, the same shape; the gaps along z): the eye at
            ``distance`` and ``view_angle`` about the front layer's centre. Its ``Window`` (optional) chooses the
            image's region (``size``, ``center`` in front-layer UV ``(v, u)``) and pitch (``dx``); by default the
            whole panel at :data:`PANEL_PITCH`.
        spacing: the largest UV distance (m) between nodes (default :data:`NODE_SPACING`, the plan's); the
            interpolation error it gives is measured and reported.
        cutoff: the moiré filter's cutoff (cycles/m, as :func:`~wavemoire.moire_image`'s: full weight to 0.8
            cutoff, a raised cosine to zero at it); default the plan's low-frequency limit (half the finest layer's
            fundamental) or the image's Nyquist frequency ``1 / (2 pitch)`` where that is lower (the components
            above it would alias: left out, and said so in ``skipped``). A cutoff above either is refused.
        progress: print the stages' times (the node evaluations run as one compiled program).
    """
    fn = "render_panel"
    start = time.perf_counter()
    plan = _checks.scene(fn, scene).plan
    pp = plan.panel
    if pp is None:
        raise ValueError(f"{fn}: scene: not a panel (its plan's route is {plan.route!r}); build the layers on "
                         f"curved_panel surfaces with route='lattice'")
    local = pp.local
    low, nyquist = local.plan.low_frequency, 0.5 / pp.pitch
    skipped = ["the retinal intensity at the pixels' scale (the moiré image only: no panel-sized field)"]
    if cutoff is None:
        cutoff = min(low, nyquist)
        if nyquist < low:
            skipped.append(f"moiré components from {nyquist * 1e-3:.3g} to {low * 1e-3:.3g} cycles/mm (above the "
                           f"image's Nyquist frequency at its {pp.pitch * 1e3:.3g} mm pitch; a pitch <= "
                           f"{0.5e3 / low:.3g} mm keeps them): the image is filtered at {cutoff * 1e-3:.3g} cycles/mm")
    else:
        cutoff = _checks.static_float(fn, "cutoff", cutoff, low=1.0, unit="cycles/m")
        if cutoff > min(low, nyquist) * (1 + 1e-9):
            raise ValueError(f"{fn}: cutoff {cutoff:.4g} cycles/m is above the "
                             + (f"image's Nyquist frequency {nyquist:.4g} cycles/m (its pitch {pp.pitch:.4g} m)"
                                if nyquist < low else f"moiré's limit {low:.4g} cycles/m (half the finest "
                                                      f"layer's fundamental: the pixels lie above it)"))
    rd = jnp.result_type(local.distance)
    n_layers = len(plan.layers)
    recips = [concrete_reciprocal(local.layers[k].pattern) for k in plan.layers]

    # The nodes, and the centres of their cells (the interpolation's check).
    if spacing is None:
        (ny_n, nx_n), spacing = pp.nodes, pp.spacing
    else:
        (ny_n, nx_n), spacing = node_grid(pp.node_box, _checks.static_float(fn, "spacing", spacing, low=1e-6))
    v_n, u_n = np.linspace(*pp.node_box[:2], ny_n), np.linspace(*pp.node_box[2:], nx_n)
    node_uv = np.stack(np.meshgrid(u_n, v_n), axis=-1)  # (Ny, Nx, 2) as (u, v)
    v_c, u_c = 0.5 * (v_n[1:] + v_n[:-1]), 0.5 * (u_n[1:] + u_n[:-1])
    pick_y = np.unique(np.linspace(0, len(v_c) - 1, min(len(v_c), 6)).round().astype(int))
    pick_x = np.unique(np.linspace(0, len(u_c) - 1, min(len(u_c), 8)).round().astype(int))
    check_uv = np.stack(np.meshgrid(u_c[pick_x], v_c[pick_y]), axis=-1)
    geo = panel_geometry(pp.shape, pp.eye, pp.depths, node_uv)
    geo_check = panel_geometry(pp.shape, pp.eye, pp.depths, check_uv)
    t0 = time.perf_counter()
    values = _node_values(local, geo, rd, cutoff)
    check = _node_values(local, geo_check, rd, cutoff)
    t_nodes = time.perf_counter() - t0

    keys = _component_keys(values)
    a, fine = _coefficients(values, geo, keys, recips, cutoff)
    a_check, _ = _coefficients(check, geo_check, keys, recips, cutoff)
    a = a.reshape(len(keys), ny_n, nx_n)
    interp = np.einsum("ry,cyx,nx->crn", _spline(v_n, v_c[pick_y]), a, _spline(u_n, u_c[pick_x]))
    interp_error = float(np.linalg.norm(interp.reshape(len(keys), -1) - a_check) / np.linalg.norm(a_check))
    cf_error = float(np.linalg.norm(a.reshape(len(keys), -1) - fine) / np.linalg.norm(fine))

    # The image: the phases at every output sample, the coefficients interpolated, a block of rows at a time.
    ny, nx = pp.image_shape
    cv, cu = pp.center
    v_out = cv + (np.arange(ny) - ny // 2) * pp.pitch
    u_out = cu + (np.arange(nx) - nx // 2) * pp.pitch
    wy_all, wx = _spline(v_n, v_out), _spline(u_n, u_out)
    orders = np.asarray(keys, float).reshape(len(keys), n_layers, 2)
    cd = jnp.result_type(rd, jnp.complex64)
    a_j, wx_j, orders_j = jnp.asarray(a, cd), jnp.asarray(wx, rd), jnp.asarray(orders, rd)
    image = np.empty((ny, nx), np.float32)
    t1 = time.perf_counter()
    for r0 in range(0, ny, ROW_BLOCK):
        rows = slice(r0, min(r0 + ROW_BLOCK, ny))
        uv = np.stack(np.meshgrid(u_out, v_out[rows]), axis=-1)
        hits = _hits(pp.shape, pp.eye, pp.depths, uv)  # (N, rows, nx, 2)
        # Each layer's fractional lattice coordinates: G(m)·s = m·(B^T s), B the reciprocal vectors as columns.
        fractions = np.stack([np.mod(hits[l] @ recips[l], 1.0) for l in range(n_layers)])
        block = rows.stop - rows.start
        wy = np.zeros((ROW_BLOCK, ny_n))
        wy[:block] = wy_all[rows]
        frac = np.zeros((n_layers, ROW_BLOCK, nx, 2))
        frac[:, :block] = fractions
        out = _image_rows(jnp.asarray(wy, rd), wx_j, a_j, jnp.asarray(frac, rd), orders_j)
        image[rows] = np.asarray(out)[:block]
    t_image = time.perf_counter() - t1

    vis = values.visibility.reshape(ny_n, nx_n)
    vis_err = values.error.reshape(ny_n, nx_n)
    iy, ix = np.unravel_index(np.argmax(vis), vis.shape)
    worst = {"uv": [float(x) for x in node_uv[iy, ix]], "visibility": float(vis[iy, ix]),
             "error": float(vis_err[iy, ix]), "view_angle": [float(x) for x in geo.view_angle[iy, ix]],
             "distance": float(geo.distance[iy, ix])}
    seconds = time.perf_counter() - start
    computed = (f"{ny_n} x {nx_n} nodes ({spacing * 1e3:.3g} mm apart): the local closed form at each point's "
                f"chief ray ({t_nodes:.1f} s with the {len(pick_x) * len(pick_y)} check points)",
                f"{len(keys)} moiré components, their phases traced through the surfaces at {ny} x {nx} samples "
                f"({pp.pitch * 1e3:.3g} mm) in {t_image:.1f} s",
                f"interpolation error {interp_error:.2g} (relative L2 at cell centres); closed-form truncation "
                f"{cf_error:.2g}")
    if progress:
        print(f"{fn}: " + "; ".join(computed) + f"; {seconds:.1f} s")
    return PanelMoire(image=image, pitch=pp.pitch, center=(cv, cu), visibility=vis, visibility_error=vis_err,
                      node_uv=node_uv, worst=worst, components=np.asarray(keys, int), interpolation_error=interp_error,
                      closed_form_error=cf_error, seconds=seconds, computed=computed, skipped=tuple(skipped))

