"""Strict test set-up (as in diffrax's conftest): float64 by default, no implicit rank promotion, warnings are errors.

float32 behaviour is tested explicitly by passing complex64/float32 inputs, with its own tolerances. The suite runs
under jaxtyping's runtime checker (``--jaxtyping-packages=wavemoire,beartype.beartype`` in pyproject's addopts), so
every annotation in the package is checked against the values the tests pass; ``WAVEMOIRE_TYPECHECKED``
(environment) tells the tests whether it is on: the bad-input tests expect the checker's error first for inputs that
violate an annotation.
"""

import os

import jax

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")

FAST_COMPILE = "--xla_backend_optimization_level=0 --xla_cpu_use_fusion_emitters=false"
"""The default run's time is mostly XLA compiling small programs for the first time: LLVM's lowest optimisation
level compiles them 20-40 % faster, and XLA:CPU's classic emitters instead of its fusion emitters another 30 % (the
default scene's closed form, its gradient and a render: 10.3 s -> 6.6 s of compilation); its arrays are small enough
that the slower code does not cost it back. The slow run executes large computations (the README's optimisation
evaluates a dense 16³ sweep and eight BFGS starts), where the slower code did: 408 s with these flags, so it runs
without them."""


def pytest_configure(config):
    os.environ["WAVEMOIRE_TYPECHECKED"] = "1" if config.getoption("jaxtyping_packages", default=None) else "0"
    # Before JAX starts its backend (at the first array, when the test modules are collected); notebooks and
    # subprocesses inherit it.
    if config.getoption("markexpr", default="") != "slow":
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + FAST_COMPILE).strip()


import pytest  # noqa: E402


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Drop JAX's compiled programs after each test module: the suite compiles hundreds of shapes, and keeping them
    all would hold gigabytes for the whole run (tests within a module share theirs). Measured: dropping them only
    once the process held 2 GB saved no time and raised the peak from 2.7 to 3.0 GB."""
    yield
    jax.clear_caches()


@pytest.fixture
def release_after_each_test():
    """Drop them after each test too, for modules whose tests each compile their own large scenes (the suite's peak
    memory): ``pytestmark = pytest.mark.usefixtures("release_after_each_test")``. Measured: dropping them after
    every test of every module (once the process held 1.5 GB) was 3 minutes slower by 87 % of the run."""
    yield
    jax.clear_caches()
