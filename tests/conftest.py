"""Strict test set-up (as in diffrax's conftest): float64 by default, no implicit rank promotion, warnings are errors.

float32 behaviour is tested explicitly by passing complex64/float32 inputs, with its own tolerances. The suite runs
under jaxtyping's runtime checker (``--jaxtyping-packages=wavemoire,beartype.beartype`` in pyproject's addopts), so
every annotation in the package is checked against the values the tests pass; ``WAVEMOIRE_TYPECHECKED``
(environment) tells the tests whether it is on: the bad-input tests expect the checker's error first for inputs that
violate an annotation.
"""

import ctypes
import gc
import os
import shutil
import tempfile
import weakref

import jax
import pytest

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

FAST_COMPILE = "--xla_backend_optimization_level=0 --xla_cpu_use_fusion_emitters=false"
"""The default run's time is mostly XLA compiling small programs for the first time: LLVM's lowest optimisation
level compiles them 20-40 % faster, and XLA:CPU's classic emitters instead of its fusion emitters another 30 % (the
default scene's closed form, its gradient and a render: 10.3 s -> 6.6 s of compilation); its arrays are small enough
that the slower code does not cost it back. The slow run executes large computations (the README's optimisation
evaluates a dense 16³ sweep and eight BFGS starts), where the slower code did: 408 s with these flags, so it runs
without them."""

NOTEBOOK_COMPILE = "--xla_backend_optimization_level=1 --xla_cpu_use_fusion_emitters=false"
"""The notebooks' kernels instead compile at LLVM's level 1: they evaluate the same programs many times (sweeps over
a landscape, a panel's nodes), where level 0's code runs 2.5x slower (the default scene's visibility: 25 against
10 ms an evaluation, its gradient 80 against 25 ms, for the same 4.2-4.7 s compile). The six notebooks, each run
at both levels one after the other: 258 s at level 0, 229 s at level 1 (panel 88 -> 61 s)."""

ONE_THREAD = "--xla_cpu_multi_thread_eigen=false"
"""A worker of a parallel run (``-n 2``) runs its Eigen operations (FFTs, matrix products) on one thread: two
workers on two cores, each with a pool of two, only contend."""


def pytest_configure(config):
    os.environ["WAVEMOIRE_TYPECHECKED"] = "1" if config.getoption("jaxtyping_packages", default=None) else "0"
    # Before JAX starts its backend (at the first array, when the test modules are collected); notebooks and
    # subprocesses inherit it.
    slow = config.getoption("markexpr", default="") == "slow"
    flags = os.environ.get("XLA_FLAGS", "").split()
    wanted = ([] if slow else FAST_COMPILE.split()) + (
        ONE_THREAD.split() if "PYTEST_XDIST_WORKER" in os.environ else [])
    os.environ["XLA_FLAGS"] = " ".join(flags + [f for f in wanted if f not in flags])
    if not slow:  # the notebooks' kernels (started with this process's environment) compile at their own level
        jax.devices()  # this process's backend reads the flags now, before they are switched for a kernel
        config.pluginmanager.register(_NotebookFlags(os.environ["XLA_FLAGS"]), "wavemoire-notebook-flags")
    # glibc's default of one malloc arena per thread holds freed memory in many arenas: two keep the workers', the
    # notebooks' kernels' and the subprocesses' footprints down (they inherit it; this process has started already).
    os.environ.setdefault("MALLOC_ARENA_MAX", "2")
    # A compilation cache on disk for the default run, the notebooks' kernels included (they inherit the
    # environment): the modules drop their compiled programs (below) and the notebooks start fresh processes, so
    # without it the same small programs are compiled again in each. Empty at the start of every run and removed at
    # its end; one folder per process of a parallel run (pytest-xdist's workers), so that no two processes write one
    # entry. Not for the slow run, whose few large programs are not compiled twice: 7:06 with it, 6:05 without.
    if slow:
        return
    base = os.environ.get("WAVEMOIRE_TEST_CACHE")
    if base is None:
        base = config._wavemoire_cache = tempfile.mkdtemp(prefix="wavemoire-jax-cache-")
        os.environ["WAVEMOIRE_TEST_CACHE"] = base
    mine = os.path.join(base, os.environ.get("PYTEST_XDIST_WORKER", "main"))
    os.environ.update(JAX_COMPILATION_CACHE_DIR=mine, JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
                      JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="-1")
    jax.config.update("jax_compilation_cache_dir", mine)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)


class _NotebookFlags:
    """While a notebook runs, the environment its kernel starts with has :data:`NOTEBOOK_COMPILE` instead of
    :data:`FAST_COMPILE` (a plugin, not a hook of this conftest: those are called only for the tests under it)."""

    def __init__(self, flags: str):
        self.flags = flags
        fast = FAST_COMPILE.split()
        self.notebook = " ".join([f for f in flags.split() if f not in fast] + NOTEBOOK_COMPILE.split())

    def pytest_runtest_setup(self, item):
        if item.path.suffix == ".ipynb":
            os.environ["XLA_FLAGS"] = self.notebook

    def pytest_runtest_teardown(self, item):
        os.environ["XLA_FLAGS"] = self.flags


def pytest_collection_finish(session):
    """What the imports and the collection made (modules, their functions, the checker's wrappers: 230,000 objects)
    lives for the whole run: frozen, the collections of :func:`_release` no longer walk it (test_visibility: 4.7 ->
    1.8 s in its twelve, the same peak memory)."""
    gc.freeze()


def pytest_unconfigure(config):
    if hasattr(config, "_wavemoire_cache"):
        shutil.rmtree(config._wavemoire_cache, ignore_errors=True)


LONGEST = ("test_layers.py", "test_models.py", "test_visibility.py", "test_optimize.py", "test_precision.py",
           "test_panel.py", "test_panel_tiles.py", "test_convergence.py", "test_robustness.py", "test_scene_file.py")
"""The longest test modules, longest first (item time of a parallel run at dcb50c4: 137 s for test_layers down to
30 s for test_scene_file; the others take 0.3-28 s)."""


def pytest_collection_modifyitems(config, items):
    """For a parallel run (``-n 2 --dist loadgroup``, the README's command): each test module stays on one worker
    (its tests share their compiled programs), and the notebooks run one after another on one worker (two kernels at
    once beside two workers would pass 3 GB).

    The work is handed out in the order collected (``--no-loadscope-reorder``): the notebooks first (one worker's
    first 5-6 minutes), then the longest modules, so that the run ends on short ones and both workers finish
    together (longest processing time first)."""
    rank = {name: i for i, name in enumerate(LONGEST)}
    items.sort(key=lambda item: (item.path.suffix != ".ipynb", rank.get(item.path.name, len(rank))))
    if config.pluginmanager.hasplugin("xdist"):
        for item in items:
            item.add_marker(pytest.mark.xdist_group("notebooks" if item.path.suffix == ".ipynb" else item.path.name))


try:
    _LIBC = ctypes.CDLL("libc.so.6")
except OSError:  # not glibc: nothing to trim
    _LIBC = None


class _Programs:
    """Which compiled programs a release drops: every program of the library and the tests, and none of JAX's own
    (``jnp.sin``, ``x * 2`` and the other operations run eagerly, each one small program a shape and dtype). Those
    are compiled again after a full release (``jax.clear_caches``), one lowering and one read of the disk cache
    each (12 ms against 0.02 ms kept); the run lowered 9,318 programs, 4,289 of them read back from the cache.

    Every ``jax.jit`` made after this module is imported (the library's and the tests' programs, equinox's
    ``filter_jit`` among them) is remembered, weakly, unless its function is JAX's own; a release clears their
    compiled programs and JAX's Python-side caches, but not the cache of JAX's jitted functions and of its eagerly
    run primitives. These are JAX's private caches: where they are not found, everything is dropped."""

    def __init__(self):
        self.made = weakref.WeakSet()
        try:
            from jax._src import dispatch, pjit, util
            from jax._src.interpreters import pxla
            self._make = pjit._cpp_pjit
            self.kept = (dispatch.xla_primitive_callable,)
            self.caches = util._caches
            self.executables = (pjit._pjit_lower, pxla._cached_lowering_to_hlo, pxla._cached_compilation)
        except (ImportError, AttributeError):
            self.caches = None
            return
        pjit._cpp_pjit = self._remembered

    def _remembered(self, fun, jit_info):
        jitted = self._make(fun, jit_info)
        if not (getattr(fun, "__module__", None) or "").startswith("jax."):
            self.made.add(jitted)
        return jitted

    def drop(self, traces: bool):
        """Drop the programs (with ``traces``, every Python-side cache of JAX's, the jaxprs included; else the
        lowered and compiled programs only, so that a program used again is lowered again and read back from the
        disk cache, not traced again)."""
        if self.caches is None:
            jax.clear_caches()
            return
        for jitted in list(self.made):
            jitted._clear_cache()
        caches = list(self.caches) if traces else self.executables
        for cache in caches:
            if cache not in self.kept:
                cache.cache_clear()


_PROGRAMS = _Programs()


def _release(traces: bool = True):
    """Drop the compiled programs (:class:`_Programs`) and hand the memory they held back to the system: glibc
    keeps freed memory in its arenas, so without the trim a process's footprint only grows (886 -> 472 MB after
    test_visibility). Dropping everything after each test of test_layers instead of the executables only: 132 s
    and 0.93 GB, against 121 s and 1.00 GB (and 110 s and 2.09 GB dropping nothing)."""
    _PROGRAMS.drop(traces)
    gc.collect()
    if _LIBC is not None:
        _LIBC.malloc_trim(0)


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Drop JAX's compiled programs after each test module: the suite compiles hundreds of shapes, and keeping them
    all would hold gigabytes for the whole run (tests within a module share theirs). Measured: dropping them only
    once the process held 2 GB saved no time and raised the peak from 2.7 to 3.0 GB."""
    yield
    _release()


@pytest.fixture
def release_after_each_test():
    """Drop them after each test too, for modules whose tests each compile their own large scenes (the suite's peak
    memory): ``pytestmark = pytest.mark.usefixtures("release_after_each_test")``. Measured: dropping them after
    every test of every module (once the process held 1.5 GB) was 3 minutes slower by 87 % of the run. The traces
    stay until the module ends (:meth:`_Programs.drop`)."""
    yield
    _release(traces=False)
