"""The tests' one scene factory: the stacks the tests build, with the eye and viewer they share (a 3 mm pupil at
0.3 m, focused on the front layer) unless a test says otherwise."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

import wavemoire as wm

DISTANCE = 0.3  # the viewer's distance (m)
PUPIL = 3e-3  # (m)


def eye(pupil: float | None = PUPIL, focus: float = DISTANCE) -> wm.Eye:
    return wm.Eye(pupil, focus)


def stack(layers, gaps=0.5e-3, *, pupil: float | None = PUPIL, distance: float = DISTANCE, focus: float | None = None,
          **scene) -> wm.Scene:
    """``wm.Scene(layers, gaps, eye(pupil, focus or distance), distance, **scene)``: layers front to back."""
    return wm.Scene(layers, gaps, eye(pupil, distance if focus is None else focus), distance, **scene)


def two_gratings(p1, p2, theta, *, gap=0.5e-3, **scene) -> wm.Scene:
    """An opaque-line grating of pitch ``p1`` over an emitting one of pitch ``p2`` rotated by ``theta``."""
    front = wm.Layer(wm.Lines(p1, angle=0.0), wm.Amplitude(0.0))
    rear = wm.Layer(wm.Lines(p2, angle=theta), emitter=True)
    return stack([front, rear], gap, **scene)



def independent_average(scene: wm.Scene, key, count: int, batch: int = 64):
    """The textbook random-phase average: the mean intensity ``(ny, nx)`` of ``count`` one-realization renders of
    ``scene`` (a ``"partial"`` or ``"incoherent"`` scene with ``realizations=1``) with independent keys split from
    ``key``, ``batch`` at a time. (The render's own ``realizations=K`` average is a correlated design.)"""
    if scene.realizations != 1:
        raise ValueError(f"independent_average: scene must have realizations=1; got {scene.realizations}")
    b = min(batch, count)
    if count % b:
        raise ValueError(f"independent_average: count ({count}) must be a multiple of batch ({b})")
    return _independent_sum(scene, jax.random.split(key, count).reshape(count // b, b, -1)) / count


@eqx.filter_jit
def _independent_sum(scene, keys):
    def step(total, batch):
        return total + jnp.sum(jax.vmap(lambda k: wm.render(scene, key=k).intensity[0])(batch), axis=0), None

    return jax.lax.scan(step, jnp.zeros(scene.plan.shape, jnp.result_type(scene.distance)), keys)[0]
