"""How often the ground-only descriptor differs from the any-contact one.

The paper's text counts a leg's contact "with the ground"; the lab's descriptor code (and
hexrl's default, `contact="any"`) counts any contact of the lower leg, with the floor, another
leg or the body. This runs MAP-Elites' random start genomes (2 x 200, genes U(0, 1) mapped to
the shipped configs' parameter ranges) on both, with the same physics and reset noise, and
prints the share of episodes whose descriptor differs, the mean and largest difference, and
the share that would land in another archive cell at 4 and 5 bins.

    python benchmarks/descriptor_contact.py [--genomes 400]
"""

from __future__ import annotations

import argparse

import torch

from hexrl.algorithms import GridArchive, evaluate
from hexrl.envs import HexapodEnv
from hexrl.envs.task import observation_dim
from hexrl.policies import MLP

# The shipped MAP-Elites configs: net and parameter range per controller.
SETTINGS = {"open_loop": ([4, 4], 5.0), "closed_loop": ([4, 5], 1.0)}


def compare(controller: str, genomes: int, seed: int) -> dict[str, float]:
    hidden, param_range = SETTINGS[controller]
    mlp = MLP(observation_dim(controller), 18, hidden)
    genes = torch.rand(genomes, mlp.num_params, generator=torch.Generator().manual_seed(seed))
    params = (2 * genes - 1) * param_range
    out = {}
    for contact in ("any", "ground"):
        env = HexapodEnv(controller=controller, num_envs=200, seed=seed, contact=contact)
        out[contact] = evaluate(env, mlp, params)
        env.close()
    a, g = out["any"], out["ground"]
    assert torch.equal(a.fitness, g.fitness), "the contact kind must not change the physics"
    gap = (a.descriptor - g.descriptor).abs()
    row = {
        "differ": float((gap > 0).any(1).float().mean()),
        "mean_gap": float(gap.mean()),
        "max_gap": float(gap.max()),
    }
    for bins in (4, 5):
        archive = GridArchive(num_params=1, bins=bins)
        moved = archive.cell_of(a.descriptor) != archive.cell_of(g.descriptor)
        row[f"cell_{bins}"] = float(moved.float().mean())
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--genomes", type=int, default=400)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"{args.genomes} random start genomes per controller, seed {args.seed}")
    print(
        "| controller | descriptors that differ | mean gap | largest gap | "
        "other cell, 4 bins | other cell, 5 bins |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for controller in SETTINGS:
        r = compare(controller, args.genomes, args.seed)
        print(
            f"| {controller} | {r['differ']:.1%} | {r['mean_gap']:.4f} | {r['max_gap']:.3f} | "
            f"{r['cell_4']:.1%} | {r['cell_5']:.1%} |"
        )


if __name__ == "__main__":
    main()
