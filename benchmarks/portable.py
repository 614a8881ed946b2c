"""What CPU-independent arithmetic costs: the population's forward pass, and PPO's update.

(1) One control step of P = 200 closed-loop policies ([4, 5] nets, 18 joint angles in): the
    raw physics of that step (`backend.step` of 200 hexapods, every core) against
    (old) the float32 torch code hexrl ran before `hexrl.portable` (`linear` as a loop of
    float32 adds, `torch.tanh`: SIMD-dependent), and (new) `MLP.__call__` as it is (numpy
    layout, float64 products summed in order, `portable.tanh`). Ratios: policy time / physics
    time per step, per round, then the median.
(2) PPO's update on one minibatch (1,024 transitions of the closed-loop config's [5, 5]
    networks): the forward and backward as PPO trains (`nn.functional.linear`, matrix
    products) against the same with `hexrl.policies.linear` (fixed-order products, what a
    bitwise forward pass would use; its backward is still torch's, so bitwise training would
    cost more than this).

    python benchmarks/portable.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from torch import nn

from hexrl.envs import HexapodEnv, action_to_control
from hexrl.policies import MLP, MLPPolicy


def old_forward(mlp: MLP, params: torch.Tensor, observation: torch.Tensor) -> torch.Tensor:
    """The population forward pass before hexrl.portable, kept here to measure against."""
    h, at = observation, 0
    for k, (i, o) in enumerate(mlp.layers):
        weight = params[:, at : at + i * o].view(-1, o, i)
        bias = params[:, at + i * o : at + i * o + o]
        at += i * o + o
        out = bias.unsqueeze(-2)
        for j in range(i):
            out = out + h[..., j : j + 1] * weight[..., :, j].unsqueeze(-2)
        h = torch.tanh(out) if k < len(mlp.layers) - 1 or mlp.head == "tanh" else out
    return h


def _time(fn, repeats: int) -> float:
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def forward_pass(rounds: int) -> dict[str, list[float]]:
    env = HexapodEnv(controller="closed_loop", num_envs=200, seed=0)
    mlp = MLP(18, 18, [4, 5])
    params = torch.rand(200, mlp.num_params, generator=torch.Generator().manual_seed(0)) * 2 - 1
    td = env.reset()
    observation = td["observation"][:, None, :]
    control = action_to_control(mlp(params, observation)[:, 0])
    backend = env.backend
    out = {"old": [], "new": []}
    for _ in range(rounds):
        physics = _time(lambda: backend.step(control), 20)
        out["old"].append(_time(lambda: old_forward(mlp, params, observation), 200) / physics)
        out["new"].append(_time(lambda: mlp(params, observation), 200) / physics)
    env.close()
    return out


class Fixed(nn.Module):
    """`MLPPolicy`'s layers with the fixed-order `linear`, trained by autograd."""

    def __init__(self, net: MLPPolicy) -> None:
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        from hexrl.policies import linear

        h = x
        for k, layer in enumerate(self.net.layers):
            h = linear(h, layer.weight, layer.bias)
            if k < len(self.net.layers) - 1:
                h = torch.tanh(h)
        return h


def update(rounds: int) -> dict[str, list[float]]:
    torch.manual_seed(0)
    x = torch.randn(1024, 18)
    out = {"matmul": [], "fixed": []}
    nets = {}
    for name in out:
        net = MLPPolicy([18, 5, 5, 18], "linear", exact=False)
        nets[name] = (net if name == "matmul" else Fixed(net), torch.optim.Adam(net.parameters()))

    def step(name: str) -> None:
        net, optimizer = nets[name]
        loss = net(x).square().mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    for _ in range(rounds):
        for name in out:
            out[name].append(_time(lambda n=name: step(n), 50))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(1)
    r = forward_pass(args.rounds)
    print("(1) policy time / physics time per control step, 200 closed-loop [4, 5] policies")
    for name in ("old", "new"):
        print(f"  {name}: median {statistics.median(r[name]):.3f}   "
              + ", ".join(f"{x:.3f}" for x in r[name]))  # fmt: skip
    gain = [o - n for o, n in zip(r["old"], r["new"], strict=True)]
    print(f"  old - new: median {statistics.median(gain):+.3f} of a physics step")
    u = update(args.rounds)
    print("(2) PPO-sized update, 1,024 transitions, [5, 5] nets: seconds per step")
    for name in ("matmul", "fixed"):
        print(f"  {name}: median {statistics.median(u[name]) * 1e3:.2f} ms")
    ratio = [f / m for f, m in zip(u["fixed"], u["matmul"], strict=True)]
    print(f"  fixed / matmul: median {statistics.median(ratio):.2f}   "
          + ", ".join(f"{x:.2f}" for x in ratio))  # fmt: skip


if __name__ == "__main__":
    main()
