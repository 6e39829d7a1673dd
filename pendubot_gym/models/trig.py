"""sin and cos in plain float64 arithmetic, so that a compiled loop over many
angles vectorises (llvmlite has no vector math library: a call to libm's sin or cos
in a loop keeps it scalar).

The method is fdlibm's (Sun Microsystems, 1993; as in FreeBSD's msun):

1. Cody-Waite reduction by pi/2: ``n = rint(x 2/pi)`` (the 1.5 2^52 rounding trick)
   and ``x - n pi/2`` with pi/2 in three 33-bit parts and a 53-bit tail
   (``e_rem_pio2.c``'s pio2_1, pio2_2, pio2_3, pio2_3t). The products ``n pio2_k``
   are exact for ``|n| <= 2^20``, the first difference is exact (Sterbenz) and the
   next two are error-free transformations (TwoSum), so the reduced angle is a
   double-double ``y0 + y1`` with about 150 bits of pi/2: no loss near multiples
   of pi/2 (the closest double to one below ``2^20 pi/2`` is about 2^-61 from it).
2. The minimax polynomials of ``k_sin.c`` and ``k_cos.c`` on [-pi/4, pi/4]
   (errors below 2^-58), evaluated with the tail ``y1``.
3. The quadrant ``n mod 4`` picks ``+-sin(y)`` or ``+-cos(y)`` by arithmetic on the
   exact integers 0 and 1 (no branch), keeping the sign of zero.

Accurate to within 1 ulp (``tests/test_trig.py``: max 0.8 ulp against a
long-double reference) for ``|x| <= TRIG_BOUND`` (1e6 rad); beyond it, infinite or
NaN, :func:`sincos`, :func:`sin` and :func:`cos` hand ``x`` to the platform's sin and
cos (a branch that compiled code never takes below the bound), whereas
:func:`sincos_reduced` is branch-free and meaningless there: callers that
vectorise check the bound themselves (:mod:`pendubot_gym.vector.swingup`).

Every operation is a correctly rounded IEEE add, multiply or floor, in an order
that nothing may change: no fastmath (it would reassociate), and numba does not
fuse a multiply and an add into an FMA (LLVM contracts only ``fmuladd``, which
numba does not emit; ``tests/test_trig.py`` checks the compiled code against the
same formulas on numpy arrays bit for bit). So a scalar call and a vector lane
give the same bits, and so do numpy arrays: :func:`sincos_reduced` takes scalars
or arrays of any shape.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types
from numba.extending import overload, register_jitable

__all__ = ["TRIG_BOUND", "cos", "sin", "sincos", "sincos_reduced"]

#: |x| (rad) up to which the reduction is exact (|n| <= 2^20 needs |x| < 1.647e6).
TRIG_BOUND = 1.0e6

# fdlibm's e_rem_pio2.c: 2/pi, pi/2 in three 33-bit parts and the tail of the third.
_INV_PIO2 = 6.36619772367581382433e-01  # 0x3FE45F30 6DC9C883
_PIO2_1 = 1.57079632673412561417e00  # 0x3FF921FB 54400000
_PIO2_2 = 6.07710050630396597660e-11  # 0x3DD0B461 1A600000
_PIO2_3 = 2.02226624871116645580e-21  # 0x3BA3198A 2E000000
_PIO2_3T = 8.47842766036889956997e-32  # 0x397B839A 252049C1
#: 1.5 2^52: (t + _RINT) - _RINT is t rounded to the nearest integer (|t| < 2^51).
_RINT = 6755399441055744.0

# k_sin.c: sin(x) ~ x + S1 x^3 + ... + S6 x^13 on [-pi/4, pi/4].
_S1 = -1.66666666666666324348e-01  # 0xBFC55555 55555549
_S2 = 8.33333333332248946124e-03  # 0x3F811111 1110F8A6
_S3 = -1.98412698298579493134e-04  # 0xBF2A01A0 19C161D5
_S4 = 2.75573137070700676789e-06  # 0x3EC71DE3 57B1FE7D
_S5 = -2.50507602534068634195e-08  # 0xBE5AE5E6 8A2B9CEB
_S6 = 1.58969099521155010221e-10  # 0x3DE5D93A 5ACFD57C
# k_cos.c: cos(x) ~ 1 - x^2/2 + C1 x^4 + ... + C6 x^14 on [-pi/4, pi/4].
_C1 = 4.16666666666666019037e-02  # 0x3FA55555 5555554C
_C2 = -1.38888888888741095749e-03  # 0xBF56C16C 16C15177
_C3 = 2.48015872894767294178e-05  # 0x3EFA01A0 19CB1590
_C4 = -2.75573143513906633035e-07  # 0xBE927E4F 809C52AD
_C5 = 2.08757232129817482790e-09  # 0x3E21EE9E BDB4B1C4
_C6 = -1.13596475577881948265e-11  # 0xBDA8FAE9 BE8838D4


@register_jitable
def _two_diff(a, b):
    """``a - b = s + e`` exactly (Knuth's TwoSum of ``a`` and ``-b``), any magnitudes."""
    nb = -b
    s = a + nb
    bb = s - a
    return s, (a - (s - bb)) + (nb - bb)


@register_jitable
def _reduce(x):
    """``x = n pi/2 + (y0 + y1)``, ``|y0 + y1| <~ pi/4``: returns ``(n, y0, y1)``, ``n`` an
    integer as a float, ``y1`` the tail of ``y0`` (|y1| <= ulp(y0) / 2). ``|x| <= 2^20 pi/2``."""
    n = (x * _INV_PIO2 + _RINT) - _RINT
    r1 = x - n * _PIO2_1  # exact: n pio2_1 has <= 53 bits, and Sterbenz
    r2, e2 = _two_diff(r1, n * _PIO2_2)
    r3, e3 = _two_diff(r2, n * _PIO2_3)
    w = n * _PIO2_3T - (e2 + e3)  # r3 - w: this order keeps the sign of a zero
    y0 = r3 - w
    return n, y0, (r3 - y0) - w


@register_jitable
def _kernel_sin(x, y):
    """sin(x + y) for |x| <= ~pi/4 and its tail ``y`` (k_sin.c)."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@register_jitable
def _kernel_cos(x, y):
    """cos(x + y) for |x| <= ~pi/4 and its tail ``y`` (k_cos.c)."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@register_jitable
def _pick(a, b, k):
    """``a`` if ``k == 0``, ``b`` if ``k == 1``, exactly and without a branch, for finite
    ``b != 0`` when ``k == 1`` (true of the kernels' values): a zero ``a`` keeps its sign."""
    return -((-a) * (1.0 - k) - b * k)


@register_jitable(inline="always")
def sincos_reduced(x):
    """``(sin x, cos x)`` of ``x`` (rad; a float or an array of any shape, float64),
    branch-free, for ``|x| <= TRIG_BOUND`` only (beyond it the results are
    meaningless; NaN for an infinite or NaN ``x``). Within 1 ulp; the same bits for
    a scalar, a vector lane and a numpy array."""
    n, y0, y1 = _reduce(x)
    s = _kernel_sin(y0, y1)
    c = _kernel_cos(y0, y1)
    q = n - 4.0 * np.floor(n * 0.25)  # n mod 4, in {0, 1, 2, 3}
    half = np.floor(q * 0.5)  # 1 in quadrants 2 and 3
    odd = q - 2.0 * half  # 1 in quadrants 1 and 3
    # sin: s, c, -s, -c; cos: c, -s, -c, s (quadrants 0..3).
    flip = half + odd - 2.0 * half * odd  # 1 in quadrants 1 and 2
    return (1.0 - 2.0 * half) * _pick(s, c, odd), (1.0 - 2.0 * flip) * _pick(c, s, odd)


def sincos(x):
    """``(sin x, cos x)`` of ``x`` (rad; a float or an array of any shape): the
    arithmetic of :func:`sincos_reduced` for ``|x| <= TRIG_BOUND``, numpy's sin and
    cos beyond it (libm's in compiled code), NaN for inf and NaN. Floats for a float,
    arrays otherwise."""
    a = np.asarray(x, dtype=np.float64)
    with np.errstate(invalid="ignore", over="ignore"):  # NaN for inf and NaN, no warning
        s, c = sincos_reduced(a)
        far = ~(np.abs(a) <= TRIG_BOUND)
        if far.any():
            s = np.where(far, np.sin(a), s)
            c = np.where(far, np.cos(a), c)
    if a.ndim == 0:
        return float(s), float(c)
    return s, c


def sin(x):
    """sin ``x`` (rad), as :func:`sincos`."""
    return sincos(x)[0]


def cos(x):
    """cos ``x`` (rad), as :func:`sincos`."""
    return sincos(x)[1]


@overload(sincos)
def _sincos_compiled(x):  # pragma: no cover - compiled
    if isinstance(x, types.Float):

        def impl(x):
            if abs(x) <= TRIG_BOUND:
                return sincos_reduced(x)
            return math.sin(x), math.cos(x)

        return impl
    return None


@overload(sin)
def _sin_compiled(x):  # pragma: no cover - compiled
    if isinstance(x, types.Float):

        def impl(x):
            if abs(x) <= TRIG_BOUND:
                return sincos_reduced(x)[0]
            return math.sin(x)

        return impl
    return None


@overload(cos)
def _cos_compiled(x):  # pragma: no cover - compiled
    if isinstance(x, types.Float):

        def impl(x):
            if abs(x) <= TRIG_BOUND:
                return sincos_reduced(x)[1]
            return math.cos(x)

        return impl
    return None
