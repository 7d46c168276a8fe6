"""The eye (CdFr / ICdFr) against geometric optics, the Airy pattern, Parseval, adjoints and an ASM route."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference, centred, fd_step, rel_l2, refused
from scipy.special import j1

import wavemoire as wm

LAM, DE = 550e-9, 16.7e-3  # wavelength (m), air-equivalent eye length (m)


def point(n, dtype=jnp.complex128):
    return jnp.zeros((n, n), dtype).at[n // 2, n // 2].set(1.0)


def encircled_radius(intensity, pitch, fraction):
    """Radius (m) about the intensity centroid that holds ``fraction`` of the energy (plain numpy)."""
    n = intensity.shape[-1]
    y, x = centred(n, pitch)[:, None], centred(n, pitch)[None, :]
    tot = intensity.sum()
    cy, cx = (intensity * y).sum() / tot, (intensity * x).sum() / tot
    r = np.sqrt((y - cy) ** 2 + (x - cx) ** 2).ravel()
    order = np.argsort(r)
    cum = np.cumsum(intensity.ravel()[order]) / tot
    return float(np.interp(fraction, cum, r[order]))


@pytest.mark.parametrize("L", [0.2, 0.3, 2.0])
def test_magnification_and_inversion(L):
    n, dr, pupil = 256, 0.5e-6, 3e-3
    dx = dr * L / DE  # object pitch that gives a 0.5 µm retina pitch
    j0, i0 = 40, -25  # square centre, in object samples from the grid centre
    # The square is lit by a spherical wave converging on the eye lens (as an emitter seen by the eye is): a plane
    # wave would send a small off-axis square's light past the pupil, which vignettes and shifts its image.
    x = centred(n, dx)
    towards_eye = np.exp(-1j * np.pi * (x[None, :] ** 2 + x[:, None] ** 2) / (LAM * L))
    u = wm.rect_aperture((n, n), dx, 8 * dx, center=(i0 * dx, j0 * dx), dtype=jnp.float64) * towards_eye
    ur, d_r = wm.cdfr(u, dx, LAM, L, DE, wm.eye_focal_length(L, DE), pupil)
    assert np.isclose(float(d_r), dx * DE / L, rtol=1e-14)
    inten = np.abs(np.asarray(ur)) ** 2
    # Geometric image at -(d/L) x: the retina sample offsets are -(j0, i0) exactly, since d_r = dx d / L.
    ci, cj = n // 2 - i0, n // 2 - j0
    win = inten[ci - 20 : ci + 21, cj - 20 : cj + 21]
    off = np.arange(-20, 21)
    tot = win.sum()
    assert abs((win * off[:, None]).sum() / tot) <= 0.1
    assert abs((win * off[None, :]).sum() / tot) <= 0.1
    assert win.sum() / inten.sum() > 0.95  # the image is where geometric optics puts it


def test_point_in_focus_gives_the_airy_pattern():
    n, dr, L, pupil = 1024, 0.25e-6, 0.3, 3e-3
    dx = dr * L / DE
    ur, _ = wm.cdfr(point(n), dx, LAM, L, DE, wm.eye_focal_length(L, DE), pupil)
    row = np.abs(np.asarray(ur)[n // 2, n // 2 :]) ** 2
    row = row / row[0]
    first_min = next(i for i in range(1, row.size - 1) if row[i] <= row[i - 1] and row[i] <= row[i + 1])
    assert abs(first_min * dr - 1.22 * LAM * DE / pupil) <= dr
    r = np.arange(row.size) * dr
    v = np.pi * pupil * r / (LAM * DE)
    airy = np.ones_like(v)
    airy[1:] = (2 * j1(v[1:]) / v[1:]) ** 2
    k = v <= 13.4  # out to the fourth dark ring
    np.testing.assert_allclose(row[k], airy[k], atol=1e-3)


def test_defocus_blur_disc_and_energy():
    n, dr, L, focus, pupil = 1024, 0.4e-6, 0.3, 1.5, 4e-3
    dx = dr * L / DE
    ur, _ = wm.cdfr(point(n), dx, LAM, L, DE, wm.eye_focal_length(focus, DE), pupil)
    inten = np.abs(np.asarray(ur)) ** 2
    # Geometric blur disc: diameter D d |1/L - 1/L'| (9.7 waves of defocus: geometric optics holds to a few %).
    blur = pupil * DE * abs(1 / L - 1 / focus)
    diameter = 2 * np.sqrt(2) * encircled_radius(inten, dr, 0.5)  # a uniform disc holds half its energy at R/√2
    assert abs(diameter - blur) <= 0.05 * blur
    # The retina carries exactly the energy that passed the pupil: SFT to the lens plane, times the pupil.
    lens_field, dp = wm.fresnel(point(n), dx, LAM, L)
    passed = np.sum(np.abs(np.asarray(lens_field * wm.circular_aperture((n, n), dp, pupil))) ** 2) * float(dp) ** 2
    assert abs(inten.sum() * dr**2 - passed) <= 1e-6 * passed


def random_field(n, seed, dtype=jnp.complex128):
    rng = np.random.default_rng(seed)
    return jnp.asarray(rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n)), dtype)


@pytest.mark.parametrize("dtype, tol", [(jnp.complex128, 1e-10), (jnp.complex64, 1e-4)])
@pytest.mark.parametrize("focus", [0.3, 0.5])
def test_icdfr_inverts_cdfr_without_pupil(dtype, tol, focus):
    n, dx, L = 128, 6e-6, 0.3
    u = random_field(n, 0, dtype)
    f = wm.eye_focal_length(focus, DE)
    ur, d_r = wm.cdfr(u, dx, LAM, L, DE, f, check=False)
    back, d_back = wm.icdfr(ur, d_r, LAM, L, DE, f, check=False)
    assert back.dtype == dtype and np.isclose(float(d_back), dx, rtol=1e-6)
    assert rel_l2(np.asarray(back, np.complex128), np.asarray(u, np.complex128)) <= tol


@pytest.mark.parametrize("focus", [0.3, 0.45])
def test_icdfr_is_the_adjoint_with_a_pupil(focus):
    n, dx, L, pupil = 128, 6e-6, 0.3, 2.5e-3
    a, b = random_field(n, 1), random_field(n, 2)
    f = wm.eye_focal_length(focus, DE)
    ca, d_r = wm.cdfr(a, dx, LAM, L, DE, f, pupil, check=False)
    ib, d_o = wm.icdfr(b, d_r, LAM, L, DE, f, pupil, check=False)
    lhs = complex(jnp.vdot(ca, b)) * float(d_r) ** 2  # <cdfr a, b> on the retina
    rhs = complex(jnp.vdot(a, ib)) * float(d_o) ** 2  # <a, icdfr b> on the object plane
    assert abs(lhs - rhs) <= 1e-10 * abs(lhs)


def test_cdfr_equals_asm_lens_asm_at_short_distance():
    # Object at L = d: unit magnification, so both routes share one grid; 0.5 mm pupil keeps the paraxial error
    # below 1e-3 rad where the field is. The 30 µm beam is 1e-3 of its peak at the pupil edge, so the two routes'
    # different pupil samplings (2 µm here, λL/(N dx) = 4.5 µm in CdFr) do not enter.
    n, dx, L, pupil = 1024, 2e-6, DE, 0.5e-3
    f = wm.eye_focal_length(L, DE)
    x = centred(n, dx)
    u = jnp.asarray(np.exp(-((x[None, :] - 10e-6) ** 2 + (x[:, None] + 6e-6) ** 2) / (30e-6) ** 2))
    ur, d_r = wm.cdfr(u, dx, LAM, L, DE, f, pupil)
    assert np.isclose(float(d_r), dx)
    lens = wm.thin_lens((n, n), dx, jnp.float64(LAM), f) * wm.circular_aperture((n, n), dx, pupil, dtype=jnp.float64)
    ref = wm.asm(wm.asm(u, dx, LAM, L) * lens, dx, LAM, DE)
    assert rel_l2(ur, ref) <= 1e-3


def test_chromatic_defocus_orders_the_rgb_psfs():
    n, dr, L, pupil = 512, 0.4e-6, 0.5, 4e-3
    dx = dr * L / DE
    lams = jnp.asarray([632e-9, 532e-9, 473e-9])
    widths = {}
    for chromatic in (False, True):
        eye = wm.Eye(pupil, L, DE, chromatic=chromatic)
        ur, d_r = eye.image(point(n), dx, lams, L)
        assert np.allclose(np.asarray(d_r), dr)  # one retina grid for every wavelength
        widths[chromatic] = [encircled_radius(np.abs(np.asarray(ur[c])) ** 2, dr, 0.5) for c in range(3)]
    dioptres = np.abs(np.asarray(wm.thibos_defocus(lams)))
    assert np.all(np.diff(dioptres) > 0)  # |D|: R < G < B
    assert widths[True][0] < widths[True][1] < widths[True][2]
    assert all(w_on > w_off for w_on, w_off in zip(widths[True], widths[False]))
    # Blue's blur is geometric: EE50 radius of a uniform disc of diameter D d |ΔD| is its radius / √2.
    geometric = pupil * DE * dioptres[2] / 2 / np.sqrt(2)
    assert abs(widths[True][2] - geometric) <= 0.15 * geometric


def test_thibos_values():
    got = np.asarray(wm.thibos_defocus(jnp.asarray([632e-9, 532e-9, 473e-9])))
    np.testing.assert_allclose(got, [0.2154, -0.2614, -0.7155], atol=5e-4)


@pytest.mark.parametrize("focus", [2.0, 1.0])
def test_float32_at_two_metres_matches_float64(focus):
    n, dr, L, pupil = 256, 0.5e-6, 2.0, 3e-3
    dx = dr * L / DE
    u = np.asarray(wm.rect_aperture((n, n), dx, (30 * dx, 12 * dx), center=(5 * dx, -9 * dx), dtype=jnp.float64))
    f = wm.eye_focal_length(focus, DE)
    ref, _ = wm.cdfr(jnp.asarray(u, jnp.complex128), dx, LAM, L, DE, f, pupil)
    got, _ = wm.cdfr(jnp.asarray(u, jnp.complex64), jnp.float32(dx), jnp.float32(LAM), jnp.float32(L),
                     jnp.float32(DE), jnp.float32(f), jnp.float32(pupil))
    assert got.dtype == jnp.complex64
    assert rel_l2(np.abs(np.asarray(got, np.complex128)) ** 2, np.abs(np.asarray(ref)) ** 2) <= 1e-3


def test_gradients_match_finite_differences():
    n, dr, L = 64, 1e-6, 0.3
    dx = dr * L / DE
    x = centred(n, dx)
    u = jnp.asarray(np.exp(-(x[None, :] ** 2 + (x[:, None] - 3 * dx) ** 2) / (6 * dx) ** 2))
    w = jnp.asarray(np.random.default_rng(5).uniform(size=(n, n)))

    def loss(focus, pupil, lam):
        eye = wm.Eye(pupil, focus, DE)
        ur, _ = eye.image(u, dx, lam, L)
        return jnp.sum(w * jnp.abs(ur) ** 2)

    args = (0.33, 2.7e-3, 540e-9)
    grads = jax.grad(loss, argnums=(0, 1, 2))(*args)
    assert all(np.isfinite(float(g)) for g in grads)
    for k in range(3):
        def f1(s, k=k):
            a = list(args)
            a[k] = s
            return float(loss(*a))

        fd = central_difference(f1, args[k], fd_step(args[k], 1e-5))
        assert abs(float(grads[k]) - fd) <= 1e-4 * abs(fd), (k, float(grads[k]), fd)


def test_vmap_over_eight_focus_distances_compiles_once():
    n, dr, L = 128, 1e-6, 0.3
    dx = dr * L / DE
    u = point(n)

    def psf(focus):
        return wm.Eye(2e-3, focus, DE).image(u, dx, LAM, L)[0]

    foci = jnp.linspace(0.25, 0.45, 8)
    batched = jax.jit(jax.vmap(eqx.debug.assert_max_traces(psf, max_traces=1)))(foci)
    single = jax.jit(eqx.debug.assert_max_traces(psf, max_traces=1))  # the loop compiles once, not eight times
    for i, fo in enumerate(foci):
        assert rel_l2(batched[i], single(fo)) <= 1e-6


def test_eye_sampling_report_refuses_wrong_and_warns_coarse():
    f = wm.eye_focal_length(0.3, DE)
    # 5 µm pitch, 0.3 m, 3 mm pupil: pupil samples = D N dx / (λ L) = N / 11 at 550 nm.
    assert abs(wm.eye_sampling((64, 64), 5e-6, LAM, 0.3, DE, f, 3e-3).pupil_samples - 3e-3 * 64 * 5e-6 / (LAM * 0.3)) \
        <= 1e-9
    coarse = wm.eye_sampling((64, 64), 5e-6, LAM, 0.3, DE, f, 3e-3)  # 5.8 samples: coarse, not wrong
    assert coarse.ok and "pupil is under-sampled" in coarse.warnings[0]
    wrong = wm.eye_sampling((32, 32), 5e-6, LAM, 0.3, DE, f, 3e-3)  # 2.9 samples: the Airy core wraps around
    assert not wrong.ok and "need >= 4" in wrong.problems[0]
    # The smallest grids it names do work: the one for "want" has no warning, the one for "need" is ok.
    for rep, key in ((coarse, "warnings"), (wrong, "problems")):
        nmin = int(getattr(rep, key)[0].split("N >= ")[1].split()[0])
        again = wm.eye_sampling((nmin, nmin), 5e-6, LAM, 0.3, DE, f, 3e-3)
        assert again.ok and (key == "problems" or not again.warnings)
    with pytest.raises(ValueError, match=r"cdfr: the pupil is under-sampled: 2.9 samples across it, need >= 4"):
        wm.cdfr(point(32), 5e-6, LAM, 0.3, DE, f, 3e-3)
    with pytest.warns(wm.SamplingWarning, match=r"cdfr: the pupil is under-sampled: 5.8 samples across it"):
        wm.cdfr(point(64), 5e-6, LAM, 0.3, DE, f, 3e-3)
    wm.cdfr(point(32), 5e-6, LAM, 0.3, DE, f, 3e-3, check=False)  # opt-out: neither error nor warning
    with pytest.raises(ValueError, match=r"residual defocus"):
        wm.cdfr(point(256), 5e-6, LAM, 0.3, DE, wm.eye_focal_length(0.1, DE), 3e-3)


def test_coarse_pupil_at_two_metres_is_right_and_only_warned():
    # 1024², 5 µm, 3 mm pupil at 2 m gives D N dx/(λL) = 14 pupil samples (< 16) at 550 nm. The image of an
    # off-axis point must still sit where geometric optics puts it, -x d/L (inverted, magnified d/L).
    n, dx, L = 1024, 5e-6, 2.0
    u = np.zeros((n, n))
    u[n // 2, n // 2 + 40] = 1.0  # a point 200 µm off axis
    with pytest.warns(wm.SamplingWarning, match=rf"{3e-3 * n * dx / (LAM * L):.1f} samples across it"):
        ur, dr = wm.cdfr(jnp.asarray(u), dx, LAM, L, DE, wm.eye_focal_length(L, DE), 3e-3)
    i = np.abs(np.asarray(ur)) ** 2
    x = centred(n, float(dr))
    expect = -40 * dx * DE / L
    # Centroid over the Airy core (radius 1.22 λd/D; the periodic window folds the far rings over).
    core = np.abs(x - expect) <= 0.8 * 1.22 * LAM * DE / 3e-3
    profile = i.sum(axis=0)[core]
    centroid = float(np.sum(profile * x[core]) / profile.sum())
    assert abs(centroid - expect) <= 0.01 * float(dr)


@pytest.mark.parametrize(
    "args, match",
    [
        ({"distance": np.nan}, "distance must be finite and > 0"),
        ({"wavelength": 0.0}, "wavelength must be finite and > 0"),
        ({"dx": -5e-6}, "dx must be finite and > 0"),
        ({"shape": (-64, 64)}, r"shape must be a pair of positive ints"),
        ({"pupil_diameter": -3e-3}, "pupil_diameter must be finite and > 0"),
        ({"defocus": np.inf}, "defocus must be finite"),
        ({"extent": (1e-3,)}, "extent must be a pair"),
    ],
)
def test_eye_sampling_validates_its_inputs(args, match):
    kw = dict(shape=(64, 64), dx=5e-6, wavelength=LAM, distance=0.3, eye_length=DE, focal_length=0.0157,
              pupil_diameter=3e-3)
    kw.update(args)
    with refused(f"eye_sampling: {match}", "extent" if "extent" in args else None):
        wm.eye_sampling(**kw)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"distance": 0.0}, "distance must be finite and > 0"),
        ({"distance": -0.3}, "distance must be finite and > 0"),
        ({"pupil_diameter": -1e-3}, "pupil_diameter must be finite and > 0"),
        ({"eye_length": 0.0}, "eye_length must be finite and > 0"),
        ({"wavelength": 0.0}, "wavelength must be finite and > 0"),
        ({"focal_length": 0.0}, "focal_length must be finite and > 0"),
    ],
)
def test_bad_input(kwargs, match):
    args = {"wavelength": LAM, "distance": 0.3, "eye_length": DE, "focal_length": 0.0157, "pupil_diameter": 3e-3}
    args.update(kwargs)
    with pytest.raises(ValueError, match=f"cdfr: {match}"):
        wm.cdfr(point(256), 5e-6, **args)
    with pytest.raises(ValueError, match="eye_focal_length: focus_distance must be finite and > 0"):
        wm.eye_focal_length(0.0, DE)
