"""The closed-form moiré as it was computed before the harmonics were chosen by what reaches the eye: every order
combination of the layers' harmonics up to a fixed band on a dense grid over the ``2N`` integer axes, the
intensity's autocorrelation by one zero-padded FFT (the comparator "an explicit 4 f_c evaluation" of
``benchmarks/accuracy.py``; kept here, out of the library, as the baseline it replaced).
"""

from __future__ import annotations


import equinox as eqx
import jax.numpy as jnp
import numpy as np

from wavemoire import _memory
from wavemoire._fft import fast_length
from wavemoire._numerics import safe_sqrt
from wavemoire.moire.csf import contrast_sensitivity, cycles_per_degree
from wavemoire.moire.spectrum import eye_transfer, gap_transfer
from wavemoire.retina.view import view_rotation


def _dense(scene, k, band, lam, channel, radius, projection, complex_dtype):
    """Layer ``k``'s coefficients on its dense order grid and the front-plane (eye-frame) frequencies of the grid."""
    layer = scene.layers[k]
    scale = scene.distance / radius
    orders = layer.pattern.band_orders(band, scale=scale)
    _, h = layer.series(band, lam, channel=channel if layer.emitter else None, scale=scale)
    lo = orders.min(axis=0)
    shape = tuple(int(x) for x in orders.max(axis=0) - lo + 1)
    idx = orders - lo
    dense = jnp.zeros(shape, complex_dtype).at[idx[:, 0], idx[:, 1]].set(h.astype(complex_dtype))
    grid = np.stack(np.meshgrid(*(np.arange(n) + lo[a] for a, n in enumerate(shape)), indexing="ij"), axis=-1)
    b = layer.pattern.reciprocal() / scale  # columns: front-plane reciprocal vectors (layer frame)
    g_layer = jnp.asarray(grid, b.dtype) @ b.T  # (n1, n2, 2)
    return dense, g_layer, g_layer @ projection.T, lo


def lattice_spectrum(scene, band, *, fn: str = "visibility"):
    """The moiré components of the scene's coherent retinal intensity (module docstring).

    Returns ``(orders, frequency, component)``: static integer orders ``(M, 2N)`` of the moiré components (one of
    each ``±m``), their front-plane frequencies ``(M, 2)`` (cycles/m, the eye's frame) and complex coefficients
    ``(M,)`` relative to the mean (``2 |component|`` is the contrast), summed over the lit channels.
    """
    plan = scene.plan
    used = list(plan.layers)
    n = len(used)
    rd = jnp.result_type(scene.distance)
    cd = jnp.result_type(rd, jnp.complex64)
    L = scene.distance
    theta, phi = scene.view_angle[0], scene.view_angle[1]
    cos_t = jnp.cos(theta)
    depth = jnp.concatenate([jnp.zeros(1, rd), jnp.cumsum(scene.gaps)])
    radii = L + depth / cos_t  # along the line of sight
    rot = view_rotation(theta, phi)
    # Layer frame -> eye frame: x_eye = P x; frequencies G_eye = P^-T G.
    projection = jnp.linalg.inv(rot[:2, :2]).T
    window = plan.window
    total, dc, shapes = None, 0.0, None
    for i, emitters in enumerate(plan.emitters):
        if not emitters:
            continue
        lam = jnp.asarray(scene.wavelengths[i], rd)
        channel = emitters[0][1]
        layers = [_dense(scene, k, band, lam, channel, radii[k], projection, cd) for k in used]
        shapes = [d.shape for d, _, _, _ in layers]
        if i == next(j for j, e in enumerate(plan.emitters) if e):
            padded = tuple(fast_length(2 * s - 1) for shape in shapes for s in shape)
            _memory.require_memory(fn, 16 * 6 * float(np.prod(padded)), f"the lattice spectrum of {n} layers "
                                   f"({' x '.join(str(s) for s in padded)} order combinations)")
        amplitude = _combine(scene, used, layers, lam, radii, theta, phi, window, cd)
        spectrum = jnp.fft.ifftn(jnp.abs(jnp.fft.fftn(amplitude, s=padded)) ** 2)
        total = spectrum if total is None else total + spectrum
        dc = dc + jnp.sum(jnp.abs(amplitude) ** 2)
    index, orders = _moire_indices(shapes, padded)
    component = total[index] / dc
    # F(m) = Σ_k G_k(m_k) for the moiré orders (eye frame).
    freq = 0
    for j, k in enumerate(used):
        b = scene.layers[k].pattern.reciprocal() / (L / radii[k])
        freq = freq + jnp.asarray(orders[:, 2 * j:2 * j + 2], rd) @ (projection @ b).T
    return orders, freq, component


def _combine(scene, used, layers, lam, radii, theta, phi, window, cd):
    """``A(i)`` on the ``2N``-axis grid of order combinations (module docstring)."""
    n = len(used)
    L = scene.distance

    def expand(a, j, trailing=0):
        # Place layer j's two order axes among the 2N axes.
        shape = [1] * (2 * n) + list(a.shape[2:])
        shape[2 * j], shape[2 * j + 1] = a.shape[0], a.shape[1]
        return jnp.reshape(a, shape)

    amp = 1.0
    for j, (dense, _, _, _) in enumerate(layers):
        amp = amp * expand(dense, j)
    # The light heads for the eye: a carrier s0 = sin θ / λ along the azimuth in the layer frame.
    carrier = jnp.reshape(jnp.sin(theta) / lam * jnp.stack([jnp.cos(phi), jnp.sin(phi)]), (1,) * (2 * n) + (2,))
    root0 = jnp.cos(theta)  # sqrt(1 - λ² |s0|²)
    behind = 0.0  # Σ_{j>k} G_j in the layer frame
    for j in range(n - 1, 0, -1):
        behind = behind + expand(layers[j][1], j)
        k = used[j - 1]
        z = scene.gaps[k] * L**2 / (radii[k] * radii[used[j]])
        amp = amp * gap_transfer(behind, carrier, root0, lam, z, cd)
    f_eye = 0.0
    for j in range(n):
        f_eye = f_eye + expand(layers[j][2], j)
    f2 = jnp.sum(f_eye**2, axis=-1)
    return amp * eye_transfer(scene, f2, lam, window, cd)


def _moire_indices(shapes, padded):
    """Flat indices into the padded autocorrelation of every moiré order difference (two or more layers nonzero),
    one of each ``±m``, and the orders ``(M, 2N)``."""
    axes = [np.arange(-(s - 1), s) for shape in shapes for s in shape]
    grids = np.meshgrid(*axes, indexing="ij")
    orders = np.stack([g.ravel() for g in grids], axis=-1)
    n = len(shapes)
    nonzero = np.stack([np.any(orders[:, 2 * j:2 * j + 2] != 0, axis=1) for j in range(n)], axis=1)
    moire = np.sum(nonzero, axis=1) >= 2
    # One of each ±m: the first nonzero order positive.
    first = np.argmax(orders != 0, axis=1)
    positive = orders[np.arange(len(orders)), first] > 0
    orders = orders[moire & positive]
    index = tuple(np.mod(orders[:, a], padded[a]) for a in range(orders.shape[1]))
    return index, orders


@eqx.filter_jit
def visibility(scene, band):
    """Barten-weighted Minkowski (β = 2) visibility of the dense evaluation at ``band`` (cycles/m)."""
    _, freq, component = lattice_spectrum(scene, band)
    u = cycles_per_degree(safe_sqrt(jnp.sum(freq**2, axis=-1)), scene.distance)
    s = contrast_sensitivity(u)
    x2 = s**2 * 4 * (jnp.real(component) ** 2 + jnp.imag(component) ** 2)
    return jnp.sqrt(jnp.sum(x2))
