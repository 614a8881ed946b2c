"""Elementwise maths that rounds the same on every x86-64 CPU.

torch and numpy pick their kernels for transcendental functions (`tanh`, `pow`, `exp`, the
Box-Muller `log` and `cos` of `randn`) by the CPU they find: SIMD implementations for the
vector's full width, the scalar C library for the remainder, and which elements fall in the
remainder depends on the vector width (AVX2 or AVX-512). The results differ in the last bits,
and a run that branches on them (an archive keeping one elite or another) ends somewhere else.

The basic IEEE operations (+, -, *, /, sqrt, comparisons, rounding to an integer) are
correctly rounded by every implementation, scalar or vector, so a function written with only
those computes the same bits everywhere. The functions here are written so, evaluated in
float64 and rounded once to float32. `power` (and the series that build `tanh`'s table) err
by less than 1e-14 relative before that rounding, `tanh` by less than 1e-9, so each agrees
with the correctly rounded float32 result but for about 1 input in 1,000 (tanh) or fewer
(power), and is then 1 ulp off (`tests/test_portable.py`). Written by hand because neither
torch nor numpy offers a CPU-independent transcendental function.
"""

from __future__ import annotations

import math

import numpy as np
import torch

_LN2 = 0.6931471805599453
"""ln 2, correctly rounded, as a literal: no library's `log` enters a constant either."""
_EXP_TERMS = 13
"""Taylor terms of expm1 on |r| <= ln(2)/2: the first left out, 0.347^14 / 14!, is 4e-18."""
_LOG_TERMS = 12
"""Odd terms of log's atanh series on |s| <= 0.172: the first left out, 2 s^25 / 25, is 6e-21."""
_TANH_SATURATES = 9.1
"""tanh(x) rounds to 1 in float32 for x above about 9.01 (tanh(9.1) = 1 - 2.5e-8)."""


def _pow2(k: torch.Tensor) -> torch.Tensor:
    """2^k, exact, for integral float64 `k` in [-1022, 1023]: the IEEE exponent field set
    directly, so no library's `exp2` is involved."""
    return ((k.to(torch.int64) + 1023) << 52).view(torch.float64)


def _expm1(y: torch.Tensor) -> torch.Tensor:
    """e^y - 1 for float64 `y` in [-700, 700], without cancellation near 0.

    y = k ln 2 + r with |r| <= ln(2)/2, expm1(r) by its Taylor series, then
    e^y - 1 = 2^k expm1(r) + (2^k - 1).
    """
    k = torch.round(y / _LN2)
    r = y - k * _LN2
    series = torch.full_like(r, 1.0 / math.factorial(_EXP_TERMS))
    for n in range(_EXP_TERMS - 1, 0, -1):
        series = series * r + 1.0 / math.factorial(n)
    scale = _pow2(k)
    return scale * (series * r) + (scale - 1.0)


def _exp(y: torch.Tensor) -> torch.Tensor:
    """e^y for float64 `y` in [-700, 700]: `_expm1`'s reduction, as 2^k (1 + expm1(r))."""
    k = torch.round(y / _LN2)
    r = y - k * _LN2
    series = torch.full_like(r, 1.0 / math.factorial(_EXP_TERMS))
    for n in range(_EXP_TERMS - 1, 0, -1):
        series = series * r + 1.0 / math.factorial(n)
    return _pow2(k) * (series * r + 1.0)


def _taylor_tanh(x: torch.Tensor) -> torch.Tensor:
    """tanh of float64 `x` from `_expm1`: sign(x) m / (m + 2), m = e^(2|x|) - 1. Accurate
    (1e-15 relative) but 40 operations; it builds `tanh`'s table."""
    a = x.abs().clamp(max=_TANH_SATURATES)
    m = _expm1(2.0 * a)
    t = m / (m + 2.0)
    return torch.where(x < 0, -t, t)


_TANH_STEP = 1.0 / 64
"""The table's spacing in u = x^2 (a power of two, so u / step and its fraction are exact)."""


def _tanh_table() -> torch.Tensor:
    """`[n, 4]` float64: on each interval [j h, (j + 1) h] of u = x^2, the cubic in the fraction
    t through g = tanh(sqrt u) / sqrt u at u = (j - 1) h, ..., (j + 2) h (Lagrange), as
    coefficients of 1, t, t^2, t^3. g is smooth (even in sqrt u), and x g(x^2) keeps the
    relative error of tanh near 0 as small as g's: below 1e-9."""
    n = math.ceil(_TANH_SATURATES**2 / _TANH_STEP)
    u = torch.arange(n + 3, dtype=torch.float64) * _TANH_STEP  # nodes 0 .. n + 2
    s = u.sqrt()
    g = torch.where(u > 0, _taylor_tanh(s) / s.clamp(min=1e-300), 1.0)
    h = _TANH_STEP  # g(-h) from g's series, 1 + h/3 + 2h^2/15 + 17h^3/315 + 62h^4/2835
    before = 1.0 + h * (1.0 / 3 + h * (2.0 / 15 + h * (17.0 / 315 + h * (62.0 / 2835))))
    g = torch.cat([torch.tensor([before], dtype=torch.float64), g])  # g[j] is node j - 1
    f_1, f0, f1, f2 = g[:n], g[1 : n + 1], g[2 : n + 2], g[3 : n + 3]
    c1 = -f_1 / 3.0 - f0 / 2.0 + f1 - f2 / 6.0
    c2 = (f_1 + f1) / 2.0 - f0
    c3 = (f2 - f_1) / 6.0 + (f0 - f1) / 2.0
    return torch.stack([f0, c1, c2, c3], dim=-1)


TANH_TABLE = _tanh_table()
"""`tanh`'s table, `[n, 4]` float64; the same bits on every CPU, as it is made of basic
operations only. Modules that compile with TorchScript hold it as a buffer."""


def tanh_from(
    x: torch.Tensor,
    table: torch.Tensor,
    saturates: float = _TANH_SATURATES,
    inverse_step: float = 1.0 / _TANH_STEP,
) -> torch.Tensor:
    """`tanh` with its table passed in, and its constants as defaults: TorchScript compiles
    this, and it reads no global tensor or float."""
    a = x.to(torch.float64).clamp(-saturates, saturates)
    position = (a * a * inverse_step).nan_to_num(0.0)  # a NaN reads row 0, and stays NaN
    j = position.floor().clamp(max=table.shape[0] - 1)
    t = position - j
    c = table[j.to(torch.int64)]
    g = c[..., 0] + t * (c[..., 1] + t * (c[..., 2] + t * c[..., 3]))
    return (a * g).to(x.dtype)


def tanh(x: torch.Tensor) -> torch.Tensor:
    """tanh, elementwise, the same bits on every CPU: x g(x^2), g = tanh(sqrt u) / sqrt u from
    a table of cubics (`TANH_TABLE`), in float64, rounded once. In float32 it is the correctly
    rounded tanh for all but about 1 input in 1,000 (where it is 1 ulp off), and it saturates
    to +-1 where float32's tanh does.

    Args:
        x: float32 (or float64) tensor of any shape.

    Returns:
        a tensor of `x`'s shape and dtype.
    """
    return tanh_from(x, TANH_TABLE)


_TANH_COLUMNS = TANH_TABLE.numpy().T.copy()
"""`TANH_TABLE` as `[4, n]`, so that a lookup gives each coefficient as one contiguous array."""


def tanh_numpy(x: np.ndarray) -> np.ndarray:
    """`tanh_from`'s operations, one for one, on a numpy array: the same bits, in a quarter of
    torch's time on small arrays (`MLP` runs populations with it). A NaN reads the table's
    last row instead of its first, and stays NaN.

    Args:
        x: a float32 array of any shape.

    Returns:
        a float32 array of `x`'s shape.
    """
    # maximum then minimum is clip's result (NaN stays NaN), without np.clip's Python wrapper.
    a = np.minimum(np.maximum(x.astype(np.float64), -_TANH_SATURATES), _TANH_SATURATES)
    position = a * a
    position *= 1.0 / _TANH_STEP
    j = np.floor(np.fmin(position, _TANH_COLUMNS.shape[1] - 1))  # fmin: NaN gives the bound
    t = position
    t -= j
    c = np.take(_TANH_COLUMNS, j.astype(np.intp), axis=1)
    g = c[3] * t
    g += c[2]
    g *= t
    g += c[1]
    g *= t
    g += c[0]
    g *= a
    return g.astype(np.float32)


def _log(x: torch.Tensor) -> torch.Tensor:
    """The natural log of positive, finite float64 `x`.

    x = f 2^e with f in [sqrt(1/2), sqrt(2)) (`frexp` reads the exponent field, exactly),
    then log(f) = 2 atanh(s) with s = (f - 1) / (f + 1), by its series.
    """
    f, e = torch.frexp(x)  # f in [0.5, 1)
    low = f < math.sqrt(0.5)
    f = torch.where(low, f * 2.0, f)
    e = e.to(torch.float64) - low.to(torch.float64)
    s = (f - 1.0) / (f + 1.0)
    s2 = s * s
    series = torch.full_like(s, 1.0 / (2 * _LOG_TERMS - 1))
    for n in range(_LOG_TERMS - 2, -1, -1):
        series = series * s2 + 1.0 / (2 * n + 1)
    return 2.0 * s * series + e * _LN2


def power(x: torch.Tensor, exponent: float) -> torch.Tensor:
    """`x ** exponent` for non-negative finite `x` and a scalar `exponent` > 0, the same bits on
    every CPU: e^(exponent log x), with 0 ** exponent = 0.

    Args:
        x: float32 (or float64) tensor, every element >= 0.
        exponent: a positive float.

    Returns:
        a tensor of `x`'s shape and dtype.

    Raises:
        ValueError: `exponent` is not positive.
    """
    if not exponent > 0:
        raise ValueError(f"exponent must be > 0, got {exponent}")
    x64 = x.to(torch.float64)
    positive = x64 > 0
    y = exponent * _log(torch.where(positive, x64, 1.0))
    return torch.where(positive, _exp(y), 0.0).to(x.dtype)


def randn(
    *shape: int,
    generator: torch.Generator | None = None,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str | None = None,
) -> torch.Tensor:
    """Standard normal samples `[*shape]` of `dtype`, the same bits on every CPU.

    torch's float32 `randn` takes an AVX2 Box-Muller kernel on AVX2 machines and the scalar one
    elsewhere; its float64 `randn` takes the scalar one (the C library's `log`, `cos` and
    `sin`) on every CPU, so the samples are drawn in float64 and rounded once. It consumes
    `generator` (default: torch's global one) as a float64 `randn` of that shape does.
    """
    draw = torch.randn(shape, dtype=torch.float64, generator=generator, device=device)
    return draw.to(dtype)


def _dot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Column-wise dot products of float64 `[R, C]` (or `[R]`) tensors, added in row order
    (`cumsum` adds one after the other on the CPU; `sum` adds in SIMD-width blocks)."""
    return (a * b).cumsum(0)[-1]


def orthogonal(rows: int, cols: int, gain: float, generator: torch.Generator) -> torch.Tensor:
    """`[rows, cols]` float32 like `torch.nn.init.orthogonal_`: a normal matrix's QR factor
    (R's diagonal made positive), times `gain`, the same bits on every CPU.

    The normal draws are `randn`'s, and Q comes from Gram-Schmidt (twice, which keeps the
    columns orthogonal to float64 rounding) with `cumsum`-ordered dot products, instead of
    LAPACK's QR, whose blocking follows the CPU. In exact arithmetic this is the same Q; the
    draws differ from `orthogonal_`'s float32 ones.

    Raises:
        ValueError: a size below 1.
    """
    if rows < 1 or cols < 1:
        raise ValueError(f"rows and cols must be >= 1, got {rows} and {cols}")
    a = randn(rows, cols, generator=generator, dtype=torch.float64)
    if rows < cols:
        a = a.T
    q = torch.zeros_like(a)
    for j in range(a.shape[1]):
        v = a[:, j]
        for _ in range(2):
            v = v - (q[:, :j] * _dot(q[:, :j], v[:, None])).cumsum(1)[:, -1] if j else v
        q[:, j] = v / _dot(v, v).sqrt()
    if rows < cols:
        q = q.T
    return (q * gain).to(torch.float32).contiguous()


def total(x: torch.Tensor) -> float:
    """The sum of a tensor's elements, exactly rounded (`math.fsum`), so no SIMD reduction
    order enters: torch's `sum` adds in an order that follows the vector width."""
    return math.fsum(x.detach().reshape(-1).tolist())


def mean(x: torch.Tensor) -> float:
    """`total(x) / x.numel()`; NaN for an empty tensor."""
    return total(x) / x.numel() if x.numel() else float("nan")
