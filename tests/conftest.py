"""Strict test set-up (as in diffrax's conftest): float64 by default, no implicit rank promotion, warnings are errors.

float32 behaviour is tested explicitly by passing complex64/float32 inputs, with its own tolerances.
"""

import jax

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
