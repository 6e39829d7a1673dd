"""pendubot_gym.models.trig: sin and cos in plain float64 arithmetic (fdlibm's
reduction and kernels, branch-free) that numba vectorises. Within 1 ulp of the exact
values for |x| <= TRIG_BOUND, the same bits compiled (scalar or vector lanes) and on
numpy arrays (no FMA, no reassociation), the platform's sin and cos beyond."""

import math
import platform
import re

import numba
import numpy as np
import pytest

from pendubot_gym.models import trig

LONG = np.finfo(np.longdouble).nmant >= 63  # x86's 80-bit long double: 11 bits to spare


@numba.njit
def _lanes(x, s, c):  # a loop LLVM vectorises
    for i in range(x.shape[0]):
        s[i], c[i] = trig.sincos_reduced(x[i])


@numba.njit
def _scalar(x, s, c):  # the branching front end, one argument at a time
    for i in range(x.shape[0]):
        s[i], c[i] = trig.sincos(x[i])


@numba.njit
def _separate(x, s, c):  # sin and cos on their own
    for i in range(x.shape[0]):
        s[i] = trig.sin(x[i])
        c[i] = trig.cos(x[i])


def compiled(x, f=_lanes):
    x = np.ascontiguousarray(x, dtype=np.float64)
    s, c = np.empty_like(x), np.empty_like(x)
    f(x, s, c)
    return s, c


def ulp_error(y, exact):
    """(y - exact) in ulps of the exact value (long doubles)."""
    ulp = np.spacing(np.abs(exact.astype(np.float64))).astype(np.longdouble)
    return ((y.astype(np.longdouble) - exact) / ulp).astype(np.float64)


def bits(a):
    return np.asarray(a, dtype=np.float64).view(np.uint64)


def arguments():
    """Random angles over ranges up to the bound, and edge cases."""
    rng = np.random.default_rng(2024)
    parts = [rng.uniform(-hi, hi, 200_000) for hi in (np.pi / 4, 4.0, 100.0, 1e4, 1e5, 1e6)]
    parts.append(np.geomspace(1e-300, 1e6, 20_000) * rng.choice([-1.0, 1.0], 20_000))
    k = np.arange(-4000, 4001, dtype=np.float64)
    quarter = k * (np.pi / 4)  # the doubles near multiples of pi/4 ...
    parts += [quarter, np.nextafter(quarter, np.inf), np.nextafter(quarter, -np.inf)]
    big = rng.integers(1, 636_000, 20_000) * (np.pi / 2)  # ... and of pi/2 up to 1e6
    parts += [big, np.nextafter(big, np.inf), np.nextafter(big, -np.inf)]
    parts.append(np.array([0.0, -0.0, 5e-324, -5e-324, 1e-300, 2.0**-27, 0.5, 1e6, -1e6]))
    return np.concatenate(parts)


X = arguments()


@pytest.mark.skipif(not LONG, reason="needs an 80-bit long double as the reference")
def test_within_one_ulp_of_the_exact_values_up_to_the_bound():
    """sin and cos of 1.3M arguments (random up to 1e6 rad, geometric from 1e-300,
    near multiples of pi/4 and pi/2) within 1 ulp of the long-double values (fdlibm's
    own sin and cos are within 1 ulp too; glibc's are within 0.52 here)."""
    s, c = compiled(X)
    xl = X.astype(np.longdouble)
    es, ec = ulp_error(s, np.sin(xl)), ulp_error(c, np.cos(xl))
    assert np.abs(es).max() < 0.9 and np.abs(ec).max() < 0.9, (np.abs(es).max(), np.abs(ec).max())
    # correctly rounded but for a few percent of the arguments, by at most 1 ulp from numpy
    for ours, theirs in ((s, np.sin(X)), (c, np.cos(X))):
        off = ours != theirs
        assert off.mean() < 0.05
        assert np.all(np.abs(ours[off] - theirs[off]) <= np.spacing(np.abs(theirs[off])))


def test_cancellation_near_multiples_of_half_pi_against_mpmath():
    """The doubles nearest n pi/2 (n up to 2^19, and the first 3000), where x - n pi/2
    is 1e-16 .. 1e-22 and a short pi/2 would lose every digit: within 1 ulp of
    mpmath's values at 200 bits."""
    mpmath = pytest.importorskip("mpmath")
    mpmath.mp.prec = 200
    rng = np.random.default_rng(7)
    n = np.concatenate([np.arange(1, 3000), [3712, 204551], rng.integers(3000, 2**19, 2000)])
    x = np.array([float(mpmath.mpf(int(k)) * mpmath.pi / 2) for k in n])
    s, c = compiled(x)
    for values, f in ((s, mpmath.sin), (c, mpmath.cos)):
        err = []
        for v, arg in zip(values, x, strict=True):
            e = f(mpmath.mpf(float(arg)))
            err.append(abs(float((mpmath.mpf(float(v)) - e) / np.spacing(abs(float(e))))))
        assert max(err) < 0.9, max(err)


def test_edge_values():
    """sin(+-0) = +-0 and cos(+-0) = 1; sin x = x and cos x = 1 below 2^-27; +-1 at
    the doubles of pi/2, -pi/2 and pi (correctly rounded); NaN for inf and NaN; the
    Python front ends' types."""
    tiny = np.array([0.0, -0.0, 5e-324, -5e-324, 1e-300, -1e-20, 2.0**-28])
    s, c = compiled(tiny)
    assert np.array_equal(bits(s), bits(tiny))  # the sign of zero kept
    assert np.all(c == 1.0)
    assert math.copysign(1.0, trig.sin(-0.0)) == -1.0 and trig.cos(-0.0) == 1.0
    assert trig.sin(np.pi / 2) == 1.0 and trig.cos(0.0) == 1.0
    assert trig.cos(np.pi) == -1.0 and trig.sin(-np.pi / 2) == -1.0
    for v in (np.inf, -np.inf, np.nan):
        assert all(math.isnan(t) for t in trig.sincos(v))
        assert all(math.isnan(t) for t in compiled(np.array([v]), _scalar)[0])
    assert isinstance(trig.sin(0.3), float) and isinstance(trig.sincos(0.3)[1], float)
    assert trig.cos(np.zeros((2, 3))).shape == (2, 3)


def test_beyond_the_bound_the_platform_functions():
    """|x| > TRIG_BOUND (and inf, NaN): numpy's sin and cos for arrays, libm's compiled
    (the branch the vectorised callers check for themselves)."""
    x = np.array([trig.TRIG_BOUND * 1.0000001, -3e6, 1e12, 1e300, -1e308])
    s, c = trig.sincos(x)
    assert np.array_equal(s, np.sin(x)) and np.array_equal(c, np.cos(x))
    s2, c2 = compiled(x, _scalar)
    assert np.array_equal(s2, [math.sin(v) for v in x])
    assert np.array_equal(c2, [math.cos(v) for v in x])
    mixed = np.array([0.5, 3e6, -2.0])
    assert np.array_equal(trig.sin(mixed), [trig.sin(0.5), np.sin(3e6), trig.sin(-2.0)])


def test_compiled_lanes_scalar_code_and_numpy_arrays_give_the_same_bits():
    """The vectorised loop, the compiled scalar front end and the same formulas on numpy
    arrays agree to the last bit on every argument up to the bound: no FMA contraction,
    no reassociation, the quadrant picked exactly."""
    s, c = compiled(X)
    s1, c1 = compiled(X, _scalar)
    s2, c2 = trig.sincos_reduced(X)
    s3, c3 = trig.sincos(X)
    s4, c4 = compiled(X, _separate)
    for a in (s1, s2, s3, s4, trig.sin(X)):
        assert np.array_equal(bits(a), bits(s))
    for a in (c1, c2, c3, c4, trig.cos(X)):
        assert np.array_equal(bits(a), bits(c))


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="x86 assembly")
def test_the_compiled_loop_is_vectorised_without_fma():
    """The loop over sincos_reduced compiles to packed float64 arithmetic (SSE2's xmm or
    AVX's ymm ``mulpd``/``addpd``), with no fused multiply-add."""
    compiled(np.ones(8))
    asm = _lanes.inspect_asm(_lanes.signatures[0])
    assert len(re.findall(r"\bv?(mul|add|sub)pd\b", asm)) > 20
    assert not re.search(r"\bvf(n?m)(add|sub)\w*(pd|sd)\b", asm)
    assert not re.search(r"\$(sin|cos)\b", asm)  # no libm call
