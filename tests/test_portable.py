"""hexrl.portable: elementwise maths from basic IEEE operations, the same bits on every CPU."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from hexrl import portable
from hexrl.policies import linear

_spec = importlib.util.spec_from_file_location(
    "fingerprints", Path(__file__).parent / "data" / "fingerprints.py"
)
fingerprints = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fingerprints)
SPECIAL = [0.0, -0.0, 1e-30, -1e-8, 1e-4, 9.0, 9.0999, 9.1, 20.0, -50.0, math.inf, -math.inf]


def _inputs() -> torch.Tensor:
    g = torch.Generator().manual_seed(0)
    wide = torch.randn(200_000, generator=g) * 3
    small = (torch.rand(50_000, generator=g) - 0.5) * 1e-3
    return torch.cat([wide, small, torch.tensor(SPECIAL)])


def _ulps(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """|a - b| in units of b's float32 spacing."""
    spacing = torch.nextafter(b.abs(), torch.tensor(math.inf)) - b.abs()
    return (a.double() - b.double()).abs() / spacing.double()


def test_tanh_is_the_correctly_rounded_tanh_but_for_one_input_in_a_thousand():
    x = _inputs()
    mine, exact = portable.tanh(x), torch.tanh(x.double()).float()
    same = mine == exact
    assert same.float().mean() > 0.998
    assert (_ulps(mine[~same], exact[~same]) <= 1).all()
    assert portable.tanh(torch.tensor([20.0, -50.0, math.inf])).tolist() == [1.0, -1.0, 1.0]
    assert (
        portable.tanh(torch.tensor([-0.0])).item() == 0.0
        and math.copysign(1, portable.tanh(torch.tensor([-0.0])).item()) == -1
    )
    assert portable.tanh(torch.tensor([math.nan])).isnan().all()
    assert portable.tanh(x.double()).dtype == torch.float64


def test_numpys_tanh_is_torchs_bit_for_bit():
    x = torch.cat([_inputs(), torch.tensor([math.nan])])
    mine = torch.from_numpy(portable.tanh_numpy(x.numpy()))
    assert torch.equal(mine.nan_to_num(7.0), portable.tanh(x).nan_to_num(7.0))


def test_power_is_the_correctly_rounded_power_but_rarely():
    g = torch.Generator().manual_seed(0)
    x = torch.cat([torch.rand(100_000, generator=g) * 2, torch.tensor([0.0, 1.0, 2.0, 1e-30])])
    for exponent in (1 / 11, 1 / 21, 0.5, 1.0):
        mine, exact = portable.power(x, exponent), (x.double() ** exponent).float()
        same = mine == exact
        assert same.float().mean() > 0.999, exponent
        assert (_ulps(mine[~same], exact[~same]) <= 1).all()
    assert portable.power(torch.tensor([0.0]), 0.5).item() == 0.0
    with pytest.raises(ValueError, match="exponent must be > 0, got -1"):
        portable.power(x, -1)


def test_linear_adds_in_float64_in_input_order_and_rounds_once():
    # Terms whose float32 running sum loses the 1s: only the float64 sum, in this order, keeps
    # them (and rounds the result once).
    h = torch.tensor([[1e8, 1.0, -1e8, 1.0]])
    weight = torch.ones(1, 4)
    bias = torch.tensor([0.5])
    assert linear(h, weight, bias).item() == 2.5
    g = torch.Generator().manual_seed(1)
    h, w, b = (
        torch.randn(5, 3, 18, generator=g),
        torch.randn(5, 4, 18, generator=g),
        torch.randn(5, 4),
    )
    acc = b.double().unsqueeze(-2)
    for k in range(18):
        acc = acc + h[..., k : k + 1].double() * w[..., :, k].double().unsqueeze(-2)
    assert torch.equal(linear(h, w, b), acc.float())


def test_orthogonal_is_orthonormal_times_the_gain_and_seeded():
    for rows, cols in [(5, 18), (18, 5), (64, 64), (1, 3)]:
        w = portable.orthogonal(rows, cols, 2.0, generator=torch.Generator().manual_seed(0))
        again = portable.orthogonal(rows, cols, 2.0, generator=torch.Generator().manual_seed(0))
        assert torch.equal(w, again) and w.dtype == torch.float32
        w = w.double() / 2
        gram = w @ w.T if rows <= cols else w.T @ w
        assert torch.allclose(gram, torch.eye(min(rows, cols), dtype=torch.float64), atol=1e-6)
    with pytest.raises(ValueError, match="rows and cols must be >= 1, got 0 and 3"):
        portable.orthogonal(0, 3, 1.0, generator=torch.Generator())


def test_total_and_mean_are_exactly_rounded():
    x = torch.tensor([1e8, 1.0, -1e8, 1.0], dtype=torch.float32)
    assert portable.total(x) == 2.0 and portable.mean(x) == 0.5
    assert math.isnan(portable.mean(torch.zeros(0)))


def test_randn_is_float64_randn_rounded_once():
    mine = portable.randn(3, 40, generator=torch.Generator().manual_seed(3))
    theirs = torch.randn(3, 40, dtype=torch.float64, generator=torch.Generator().manual_seed(3))
    assert mine.dtype == torch.float32 and torch.equal(mine, theirs.float())


_DIGESTS = """
import hashlib, json, torch
from hexrl import portable
from hexrl.policies import MLP
def h(t): return hashlib.sha256(t.contiguous().numpy().tobytes()).hexdigest()
g = torch.Generator().manual_seed(0)
x = portable.randn(4099, generator=g) * 4  # torch's float32 randn differs by CPU
mlp = MLP(18, 18, [4, 5])
params = torch.rand(37, mlp.num_params, generator=g) * 2 - 1
print(json.dumps({
    "tanh": h(portable.tanh(x)),
    "power": h(portable.power(x.abs(), 1 / 11)),
    "randn": h(portable.randn(4099, generator=g)),
    "orthogonal": h(portable.orthogonal(33, 18, 1.4, generator=g)),
    "mlp": h(mlp(params, portable.randn(37, 3, 18, generator=g))),
    "cpu": torch.backends.cpu.get_cpu_capability(),
}))
"""


def test_the_same_bits_under_every_torch_capability_and_numpy_setting():
    results = []
    for env in fingerprints.cpu_settings():
        full = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
        out = subprocess.run(
            [sys.executable, "-c", _DIGESTS],
            env=full | env,
            capture_output=True,
            text=True,
            check=True,
        )
        results.append(json.loads(out.stdout))
    assert {r.pop("cpu").lower() for r in results} == {
        e["ATEN_CPU_CAPABILITY"] for e in fingerprints.cpu_settings()
    }
    assert all(r == results[0] for r in results), results
