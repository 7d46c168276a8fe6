"""Type aliases of the public signatures (jaxtyping), one home for all of them.

The test suite runs under jaxtyping's runtime checker (``--jaxtyping-packages=wavemoire,beartype.beartype``), so
these must be true of every value the kernels accept: Python numbers and tuples as well as arrays. Physical
parameters are real (ints allowed), fields may be real or complex, shapes are Python ints.
"""

from __future__ import annotations

from jaxtyping import Array, ArrayLike, Bool, Complex, Float, Inexact, Num, Real, Shaped

Number = int | float
"""A Python real number (beartype does not let ``int`` pass for ``float`` by itself)."""

Coordinate = Number | Real[ArrayLike, ""]
"""One real value: a Python number or a 0-d array (possibly traced)."""

Pair = tuple[Coordinate, Coordinate]
"""``(y, x)`` or ``(dy, dx)`` as a tuple of numbers or scalars (metres)."""

Shape2 = tuple[int, int]
"""A grid shape ``(ny, nx)``."""

Param = Real[ArrayLike, "..."]
"""A physical parameter in SI units: a scalar, or an array broadcast over the batch axes."""

Scalar = Real[ArrayLike, ""]
"""A physical scalar in SI units."""

PitchLike = Number | Real[ArrayLike, ""] | Real[ArrayLike, "2"] | Pair
"""A sample pitch in metres: one value (square pixels) or ``(dy, dx)``."""

PointLike = Real[ArrayLike, "... 2"] | Pair
"""A point ``(y, x)`` in metres, or a batch of them."""

FieldLike = Num[ArrayLike, "... ny nx"]
"""Field samples ``(..., ny, nx)``, real or complex (real is promoted)."""

AmplitudeLike = Num[ArrayLike, "..."]
"""A complex (or real) amplitude, scalar or batch."""

Vector3 = Real[ArrayLike, "3"] | tuple[Coordinate, Coordinate, Coordinate]
"""A 3-vector, e.g. a direction."""

__all__ = [
    "Array", "ArrayLike", "Bool", "Complex", "Float", "Inexact", "Num", "Real", "Shaped",
    "Number", "Coordinate", "Pair", "Shape2", "Param", "Scalar", "PitchLike", "PointLike", "FieldLike", "AmplitudeLike", "Vector3",
]
