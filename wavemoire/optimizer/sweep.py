"""``sweep``: a scene evaluated over a grid of parameter values in one jit-compiled program, sharded over every JAX
device (and host), in chunks that bound memory.

The axes are combined as an outer product in the order given; the result has their shapes leading. Each chunk of
the flattened grid is laid out along a one-axis device mesh (``Mesh(jax.devices(), ("batch",))``, ``NamedSharding``
of the batch axis; the scene replicated, the chunk vmapped), evaluated by the same compiled program (the last chunk
padded), and gathered to the host (``process_allgather`` when several processes share the mesh, after
``jax.distributed.initialize()``). On one device a chunk is mapped a batch at a time instead (``lax.map``: the memory of
``batch`` evaluations; a CPU runs a large vmapped batch of the closed form no faster than a loop of calls).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import equinox as eqx
import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .. import _checks, _memory
from ..layers.scene import Scene
from .paths import Path, check_values, parse_path

__all__ = ["sweep", "widen", "SweepInfo", "QUANTITIES"]

QUANTITIES = ("visibility", "peaks", "retina")
CHUNK_BUDGET = 1.0e9  # bytes of work arrays evaluated at once
CHUNK_ITEMS = 256
"""Evaluations per compiled call on one device (the progress bar's step; the memory is ``batch``'s)."""
CPU_BATCH = 4
"""Evaluations vmapped at once on a CPU (``lax.map``'s batch; measured fastest in ``benchmarks/optimize_ito.py``)."""
"""How often each quantity's batched program was traced (a trace is a compilation; tests read it)."""


@dataclass(frozen=True)
class SweepInfo:
    """How a sweep ran: the global device ids of the mesh, processes, the chunk (evaluations at once) and chunks,
    and the device ids that held the shards of each chunk's result."""

    devices: tuple[int, ...]
    processes: int
    chunk: int
    chunks: int
    shard_devices: tuple[tuple[int, ...], ...]


def _axis(fn, scene, name, values):
    """``(Path, values (n, *leaf))`` of one axis, checked."""
    if name == "view_angle":
        v = np.asarray(values, float)
        path = parse_path(fn, scene, "view_angle")
        if v.ndim == 1:
            v = np.stack([v, np.full_like(v, float(scene.view_angle[1]))], axis=-1)
        if v.ndim != 2 or v.shape[1] != 2:
            raise ValueError(f"{fn}: view_angle must be θ values (N,) or (θ, φ) pairs (N, 2) in radians; got shape "
                             f"{np.shape(values)}")
        if np.any(~np.isfinite(v)) or np.any((v[:, 0] < 0) | (v[:, 0] >= math.pi / 2)):
            raise ValueError(f"{fn}: view_angle θ must lie in [0, π/2) rad; got {v[:, 0].min():.4g} .. "
                             f"{v[:, 0].max():.4g}")
        if v.shape[0] == 0:
            raise ValueError(f"{fn}: view_angle: no values")
        return path, v
    path = parse_path(fn, scene, name)
    leaf_shape = tuple(np.shape(path.get(scene)))
    try:
        v = np.asarray(values, float)
    except (TypeError, ValueError):
        raise ValueError(f"{fn}: {name}: values must be numbers; got {values!r}") from None
    if v.ndim == 0 or v.shape[1:] != leaf_shape:
        raise ValueError(f"{fn}: {name}: give an array of values of shape (N, {', '.join(map(str, leaf_shape))})"
                         .replace(", )", ")") + f"; got shape {v.shape}")
    if v.shape[0] == 0 or not np.all(np.isfinite(v)):
        raise ValueError(f"{fn}: {name}: values must be a non-empty array of finite numbers")
    return path, v


VARIANTS = 27
"""Most parameter points a widened scene's closed-form selection is made to serve."""


def widen(scene, specs):
    """The scene prepared for the parameter values ``specs`` (``[(Path, values (n, *leaf)), ...]``) will give it:
    the harmonics of every pattern whose pitch an axis moves widened to cover the largest pitch
    (:meth:`~wavemoire.layers.patterns.Pattern.covering`; the set of harmonics is fixed when a pattern is made), and
    the closed-form selection made to serve a grid of points over the axes' ranges (up to ``VARIANTS``; each
    coefficient bound the largest over them), since which harmonics matter moves with the parameters."""
    for path, values in specs:
        steps = path.steps
        if len(steps) < 2 or steps[-1] != ("attr", "pitch") or steps[-2] != ("attr", "pattern"):
            continue
        where = Path(path.text, steps[:-1], None)
        pattern = where.leaf(scene)
        largest = np.array(np.asarray(pattern.pitch, float))
        v = np.asarray(values, float)
        if path.element is None:
            largest = np.maximum(largest, v.max(axis=0))
        else:
            largest[path.element] = max(largest[path.element], float(v.max()))
        scene = eqx.tree_at(where.leaf, scene, pattern.covering(largest))
    if not specs:
        return scene
    per_axis = max(2, int(VARIANTS ** (1 / len(specs))))
    points = []
    for path, values in specs:
        v = np.asarray(values, float).reshape(len(values), -1)
        picks = np.unique(np.linspace(0, len(v) - 1, min(per_axis, len(v))).round().astype(int))
        order = np.argsort(v[:, 0], kind="stable")  # spread over the range of the first component
        points.append([(path, v[order[i]]) for i in picks])
    variants = []
    for combo in itertools.product(*points):
        s = scene
        for path, value in combo:
            s = path.set(s, value.reshape(np.shape(path.get(s))))
        variants.append(s)
    return scene.reselected(variants)


def _per_evaluation_bytes(scene, quantity) -> float:
    plan = scene.plan
    if quantity == "retina":
        from ..layers.planner import complex_itemsize

        return _memory.render_bytes(plan.shape, len(plan.layers), complex_itemsize(scene), plan.route, plan.margin)
    from ..moire.selection import selection  # the closed form's pair products (its own estimate)
    from ..moire.spectrum import check_scene

    check_scene("sweep", scene)
    return selection(scene).work_bytes()


def _quantity(scene, quantity, options):
    from ..layers.render import render
    from ..moire.visibility import peak_arrays, visibility

    opts = dict(options)
    if quantity == "visibility":
        return visibility(scene, **opts)
    if quantity == "peaks":
        opts.pop("beta", None), opts.pop("source", None)
        return peak_arrays(scene, **opts)
    return render(scene).intensity


@eqx.filter_jit
def _evaluate(scene, paths: tuple[Path, ...], quantity: str, options: tuple, values, batch: int | None):
    """The chunk's evaluations: vmapped over the (sharded) chunk when ``batch`` is None, else ``batch`` at a time
    (``lax.map``: one device, memory for ``batch`` evaluations only)."""

    def one(vals):
        s = scene
        for path, v in zip(paths, vals):
            s = path.set(s, v)
        return _quantity(s, quantity, options)

    if batch is None:
        return jax.vmap(one)(values)
    return jax.lax.map(one, values, batch_size=batch)


def _replicated(tree, sharding):
    def put(x):
        if not eqx.is_array(x):
            return x
        host = np.asarray(x)
        return jax.make_array_from_callback(host.shape, sharding, lambda idx: host[idx])

    return jax.tree.map(put, tree)


def _gather(x):
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        return np.asarray(multihost_utils.process_allgather(x, tiled=True))
    return np.asarray(x)


def sweep(scene: Scene, *, quantity: str = "visibility", chunk: int | None = None, progress: bool | None = None,
          options: dict | None = None, info: bool = False, **axes):
    """Evaluate ``quantity`` over the outer product of the axes (module docstring).

    Args:
        scene: a :class:`~wavemoire.Scene`.
        quantity: ``"visibility"`` (:func:`~wavemoire.visibility`; a plain array), ``"peaks"`` (a dict of arrays of
            the most visible moiré components, :func:`~wavemoire.moire_peaks`' fields) or ``"retina"`` (the retinal
            intensity, ``(..., channels, ny, nx)``).
        chunk: evaluations per compiled call (a multiple of the device count; default: on several devices what a 1 GB
            work budget holds, vmapped; on one, ``CHUNK_ITEMS``, mapped ``CPU_BATCH`` at a time on a CPU).
        progress: a tqdm bar over chunks (default: when there are several).
        options: keyword arguments of :func:`~wavemoire.visibility` (``csf``, ``beta``, ``luminance``, ``field``,
            ``source``, ``count``).
        info: also return a :class:`SweepInfo` (devices and shards).
        axes: ``view_angle=`` θ values (N,) or (θ, φ) pairs (N, 2) (rad); ``focus=`` distances (m); or any parameter
            path (``**{"layers[0].pattern.angle": a}``) with values of its shape leading by N.
    """
    fn = "sweep"
    _checks.scene(fn, scene)
    if quantity not in QUANTITIES:
        raise ValueError(f"{fn}: quantity must be one of {list(QUANTITIES)}; got {quantity!r}")
    if not axes:
        raise ValueError(f"{fn}: give at least one axis (view_angle=, focus= or a parameter path)")
    options = dict(options or {})
    allowed = {"csf", "beta", "luminance", "field", "source", "count"}
    if set(options) - allowed:
        raise ValueError(f"{fn}: options: unknown {sorted(set(options) - allowed)}; allowed {sorted(allowed)}")
    specs = [_axis(fn, scene, name, values) for name, values in axes.items()]
    check_values(fn, scene, specs)  # what the constructors refuse, before any work
    scene = widen(scene, specs)
    if quantity == "retina" and "view_angle" in axes and scene.plan.route == "plane":
        raise ValueError(f"{fn}: view_angle: the scene renders on the plane route (built facing the eye); build it "
                         f"with route='surface' to sweep the retina over viewing angles")
    shape = tuple(v.shape[0] for _, v in specs)
    total = int(np.prod(shape))
    index = np.unravel_index(np.arange(total), shape)
    flat = [v[i] for (_, v), i in zip(specs, index)]

    devices = jax.devices()
    nd = len(devices)
    distributed = nd > 1 or jax.process_count() > 1
    per = _per_evaluation_bytes(scene, "retina" if quantity == "retina" or options.get("source") == "retina"
                                else quantity)
    fits = max(1, int(CHUNK_BUDGET // per))  # evaluations whose work arrays fit the budget at once
    if chunk is not None and not (isinstance(chunk, int) and chunk > 0 and chunk % nd == 0):
        raise ValueError(f"{fn}: chunk must be a positive multiple of the device count {nd}; got {chunk!r}")
    if distributed:  # the chunk vmapped, sharded over the devices
        batch = None
        chunk = chunk or min(fits // nd * nd or nd, -(-total // nd) * nd)
        _memory.require_memory(fn, per * chunk / nd, f"{chunk // nd} evaluations per device")
    else:  # one device: the chunk mapped a batch at a time (a CPU runs a vmapped batch no faster than a loop)
        batch = max(1, min(fits, CPU_BATCH if devices[0].platform == "cpu" else fits))
        chunk = chunk or min(total, max(CHUNK_ITEMS, batch))
        batch = min(batch, chunk)
        _memory.require_memory(fn, per * batch, f"{batch} evaluations at once")
    if quantity == "retina":
        c = len(scene.wavelengths)
        _memory.require_memory(fn, 8.0 * total * c * np.prod(scene.plan.shape), f"{total} retinal images")
    chunks = -(-total // chunk)
    padded = chunks * chunk
    flat = [np.concatenate([v, np.repeat(v[-1:], padded - total, axis=0)]) for v in flat]

    mesh = Mesh(np.array(devices), ("batch",))
    sharded = NamedSharding(mesh, PartitionSpec("batch"))
    scene_in = _replicated(scene, NamedSharding(mesh, PartitionSpec())) if distributed else scene
    paths = tuple(p for p, _ in specs)
    opts = tuple(sorted(options.items()))
    from tqdm.auto import tqdm

    show = chunks > 1 if progress is None else bool(progress)
    outs, shard_devices = [], []
    dtype = np.asarray(scene.distance).dtype
    for c in tqdm(range(chunks), desc=f"sweep {quantity}", unit="chunk", delay=2.0, disable=not show):
        part = [v[c * chunk:(c + 1) * chunk].astype(dtype) for v in flat]
        if distributed:
            part = [jax.make_array_from_callback(p.shape, sharded, lambda idx, p=p: p[idx]) for p in part]
        out = _evaluate(scene_in, paths, quantity, opts, tuple(part), batch)
        leaves = jax.tree.leaves(out)
        shard_devices.append(tuple(sorted(d.id for d in leaves[0].sharding.device_set)))
        outs.append(jax.tree.map(_gather, out))
    result = jax.tree.map(lambda *xs: np.concatenate(xs)[:total].reshape(shape + xs[0].shape[1:]), *outs)
    if info:
        return result, SweepInfo(tuple(d.id for d in devices), jax.process_count(), chunk, chunks,
                                 tuple(shard_devices))
    return result
