"""Numerical kernels that compiled code lacks: `exact_sum`, math.fsum's correctly rounded sum.

numba compiles math.fsum no more than any other Python-level builtin over an iterable, and a
plain sum would round after every term (a law that sums its terms with fsum would then move
in its last bits). This is CPython's own algorithm (Shewchuk's partials, then the half-even
fix-up across partials; mathmodule.c), so the two agree to the bit for finite terms.
"""

from __future__ import annotations

import numpy as np

from hevhil.compiled import jit


@jit
def exact_sum(values: np.ndarray) -> float:
    """The correctly rounded sum of finite `values` (as math.fsum)."""
    partials = np.empty(values.size + 1)
    n = 0
    for k in range(values.size):
        x = values[k]
        i = 0
        for j in range(n):  # for y in partials
            y = partials[j]
            if abs(x) < abs(y):
                x, y = y, x
            hi = x + y
            lo = y - (hi - x)
            if lo != 0.0:
                partials[i] = lo
                i += 1
            x = hi
        n = i
        if x != 0.0:
            partials[n] = x
            n += 1
    hi = 0.0
    if n > 0:
        n -= 1
        hi = partials[n]
        lo = 0.0
        while n > 0:  # sum from the top, stop when the sum becomes inexact
            x = hi
            n -= 1
            y = partials[n]
            hi = x + y
            lo = y - (hi - x)
            if lo != 0.0:
                break
        # make half-even rounding work across multiple partials
        if n > 0 and ((lo < 0.0 and partials[n - 1] < 0.0) or
                      (lo > 0.0 and partials[n - 1] > 0.0)):
            y = lo * 2.0
            x = hi + y
            if y == x - hi:
                hi = x
    return hi
