"""Memory estimates before heavy work: refuse a call whose arrays cannot fit, with the estimate and the limit.

Grid sizes are static (Python ints), so the estimate is made while tracing, before anything is allocated. The
limit is the memory available to this process now: ``MemAvailable`` of ``/proc/meminfo``, lowered by a cgroup
limit when one is set (containers) and by an address-space limit (``ulimit -v``, common on shared machines and
clusters), else the physical memory. A ``WAVEMOIRE_MEMORY_LIMIT`` environment variable
(bytes) overrides it, e.g. to reserve memory for other work or to test the guard.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax.numpy as jnp

GB = 1e9


def _read_int(path: str) -> int | None:
    try:
        text = Path(path).read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


ADDRESS_SPACE_SHARE = 0.5
"""The share of the address space left under ``ulimit -v`` that work arrays may take: XLA reserves virtual memory
beyond what it touches (thread stacks, its allocator's arenas, the compiled code), so the limit is hit before the
resident memory reaches it."""


def _address_space_left() -> int | None:
    """Bytes of address space this process may still map under ``ulimit -v`` (``RLIMIT_AS``), times
    :data:`ADDRESS_SPACE_SHARE`; ``None`` without a limit."""
    import resource

    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    size = 0
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmSize:"):
                size = int(line.split()[1]) * 1024
    except OSError:
        pass
    return int(max(0, soft - size) * ADDRESS_SPACE_SHARE)


def address_space_limited() -> bool:
    """Whether ``ulimit -v`` (``RLIMIT_AS``) limits this process's address space."""
    import resource

    return resource.getrlimit(resource.RLIMIT_AS)[0] != resource.RLIM_INFINITY


def require_compiled(fn: str, compiled, what: str, change: str | None = None) -> None:
    """Refuse to run a compiled XLA program (a ``jax.stages.Compiled``) whose own memory plan (its temporary
    buffer, allocated whole, its outputs and code) exceeds the available memory: under an address-space limit the
    plan counts in full, touched or not, and an estimate of the arrays alone falls short of it."""
    analysis = compiled.memory_analysis()
    if analysis is None:
        return
    need = sum(getattr(analysis, name, 0) or 0 for name in ("temp_size_in_bytes", "output_size_in_bytes",
                                                            "generated_code_size_in_bytes"))
    require_memory(fn, need, what, change)


def available_bytes() -> int:
    """Bytes this process can still allocate (best estimate; see the module docstring)."""
    override = os.environ.get("WAVEMOIRE_MEMORY_LIMIT")
    if override:
        return int(float(override))
    candidates = []
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                candidates.append(int(line.split()[1]) * 1024)
    except OSError:
        pass
    limit = _read_int("/sys/fs/cgroup/memory.max") or _read_int("/sys/fs/cgroup/memory/memory.limit_in_bytes")
    usage = _read_int("/sys/fs/cgroup/memory.current") or _read_int("/sys/fs/cgroup/memory/memory.usage_in_bytes")
    if limit is not None and limit < 1 << 60:
        candidates.append(limit - (usage or 0))
    address_space = _address_space_left()
    if address_space is not None:
        candidates.append(address_space)
    if not candidates:
        try:
            candidates.append(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
        except (ValueError, OSError, AttributeError):
            return 1 << 62
    return max(0, min(candidates))


def _gb(nbytes: float | int) -> str:
    """Bytes as GB for a message: 3 significant digits, never in exponent notation."""
    gb = nbytes / GB
    return f"{gb:.0f}" if gb >= 100 else f"{gb:.3g}" if gb >= 1e-3 else f"{gb:.6f}"


SMALLER_WINDOW = "give a smaller window (Window(size, dx); size_mm and dx_um in a scene file's [window])"
"""What a scene's render refused for its memory can change first (the planner's, the lattice synthesis', the
compiled render's refusals)."""


def require_memory(fn: str, nbytes: float | int, what: str, change: str | None = None) -> None:
    """Raise ``ValueError`` when ``nbytes`` (the call's estimated peak) exceeds the available memory; the message
    says what to change (``change``, by default the grid, the batch or the precision)."""
    limit = available_bytes()
    if nbytes > limit:
        raise ValueError(
            f"{fn}: {what} needs about {_gb(nbytes)} GB, more than the {_gb(limit)} GB available on this "
            f"machine; {change or 'use a smaller grid, a smaller batch or chunk, or complex64 inputs'}"
        )


def require_disk(fn: str, nbytes: float | int, path: str, what: str) -> None:
    """Raise ``ValueError`` when ``nbytes`` would not fit on the disk holding ``path`` (a folder that exists), with
    5 % to spare."""
    import shutil

    free = shutil.disk_usage(path).free
    if nbytes > 0.95 * free:
        raise ValueError(f"{fn}: {what} needs about {_gb(nbytes)} GB on disk, more than the {_gb(free)} GB free "
                         f"at {path!r}; choose another folder or a smaller panel")


def grid_bytes(shape, batch: int, itemsize: int, arrays: float | int) -> float:
    """Bytes of ``arrays`` grid-sized work arrays of ``itemsize`` bytes over a batch."""
    n = 1
    for s in shape:
        n *= int(s)
    return float(n) * max(int(batch), 1) * itemsize * arrays


def render_bytes(shape, layers: int, itemsize: int, route: str, margin: int = 0) -> float:
    """Bytes of one channel's render work arrays (per partial-coherence realization): complex grids of
    ``itemsize`` bytes, ``6`` on the lattice route (its window widened by ``margin`` a side: the phase tables, the
    field, the intensity and its low-pass), ``14 + 3 layers`` on the others (the layers, the fields, the gaps'
    zero-padded angular-spectrum pairs, the eye's transforms)."""
    work = (int(shape[0]) + 2 * margin, int(shape[1]) + 2 * margin)
    return grid_bytes(work, 1, itemsize, 6 if route == "lattice" else 14 + 3 * layers)


def lattice_bytes(pairs: int, box: int, components: int, combinations: int, window: int,
                  itemsize: int = 16) -> float:
    """Peak bytes of one closed-form evaluation (:mod:`wavemoire.moire.selection`): the ``pairs x box`` products of
    the pairs' transforms (``box`` the size of an order difference's box of slots), the components and the
    ``combinations x (window + box)`` amplitudes and transforms, with their gradient and a few copies (8 arrays of
    each)."""
    return float(itemsize) * 8 * (pairs * box + components + combinations * (window + box))


FACET_WORK_ARRAYS = 6
"""Complex frequency-grid work arrays per facet of a mesh spectrum. A bound, not a fit: XLA plans 0.3 to 2.1 per
facet since the face scan is checkpointed (``benchmarks/results/facets.md``, part 2), 2.5 to 4.6 before."""


def facet_bytes(frequencies: int, terms: int, faces: int, itemsize: int) -> float:
    """Bytes of a mesh spectrum's chunk of ``faces`` facets with ``terms`` texture terms on ``frequencies`` samples,
    and the grids it accumulates into."""
    return float(frequencies) * itemsize * (FACET_WORK_ARRAYS * terms * faces + 4)


def require_field_memory(fn: str, u, arrays: float | int, batch=None) -> None:
    """Refuse a kernel call on the field ``u`` (``(..., ny, nx)``) that keeps ``arrays`` grids of its size and
    dtype alive at once per element of its batch (``batch``, default the field's own batch shape)."""
    ny, nx = u.shape[-2:]
    batch = tuple(u.shape[:-2]) if batch is None else tuple(batch)
    count = 1
    for s in batch:
        count *= int(s)
    need = grid_bytes((ny, nx), count, jnp.dtype(u.dtype).itemsize, arrays)
    require_memory(fn, need, f"a {ny}x{nx} grid (batch {batch}, {arrays:g} work arrays)")


__all__ = ["available_bytes", "address_space_limited", "require_compiled", "require_memory", "require_field_memory",
           "grid_bytes", "render_bytes", "lattice_bytes", "facet_bytes", "FACET_WORK_ARRAYS", "GB", "SMALLER_WINDOW"]
