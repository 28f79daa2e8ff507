"""Pairs of training clips from one episode context under codes one component apart.

``mcenv generate --contrast 2`` renders clips in pairs that share an episode seed (scene,
objects, look, camera) and differ in one component of the code. Training with ``--pairs W``
keeps each pair in one batch and adds a loss that teaches every head of the components the
pair shares to read its two clips alike: what changed between them is evidence for the one
component that changed, and for no other head.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import torch

PAIR = 2
"""Clips per unit of the pair order: a batch of even size never splits a unit."""


def pair_units(seeds: Sequence[int | None], gen: torch.Generator) -> list[list[int]]:
    """The dataset's indices as units of two in a shuffled order: the clips of one episode seed
    two at a time (a third clip of a seed joins the clips left over), the left-over clips paired
    among themselves. Flattened, the units are an epoch's order whose pairs sit at even
    positions."""
    if any(s is None for s in seeds):
        raise ValueError("--pairs needs each clip's episode seed (a dataset from mcenv generate)")
    by_seed: dict[int, list[int]] = {}
    for i, s in enumerate(seeds):
        by_seed.setdefault(int(s), []).append(i)
    groups = [by_seed[s] for s in sorted(by_seed)]
    groups = [groups[i] for i in torch.randperm(len(groups), generator=gen).tolist()]
    units, left = [], []
    for g in groups:
        whole = len(g) - len(g) % PAIR
        units += [g[k : k + PAIR] for k in range(0, whole, PAIR)]
        left += g[whole:]
    units += [left[k : k + PAIR] for k in range(0, len(left), PAIR)]
    return [units[i] for i in torch.randperm(len(units), generator=gen).tolist()]


def batch_pairs(
    positions: Sequence[int], seeds: Sequence[int | None], targets: np.ndarray
) -> torch.Tensor:
    """(P, 3) rows (a, b, component) for a batch whose items are dataset indices ``positions``:
    the items at batch positions 2m and 2m+1 that share an episode seed and whose codes (rows of
    ``targets``) differ in exactly one component, with that component."""
    rows = []
    for m in range(0, len(positions) - 1, PAIR):
        i, j = positions[m], positions[m + 1]
        if seeds[i] is None or seeds[i] != seeds[j]:
            continue
        changed = np.flatnonzero(targets[i] != targets[j])
        if len(changed) == 1:
            rows.append((m, m + 1, int(changed[0])))
    return torch.tensor(rows, dtype=torch.long).reshape(-1, 3)


def pair_loss(logits: Mapping[str, Sequence[torch.Tensor]], pairs: torch.Tensor) -> torch.Tensor:
    """Symmetric KL divergence between a pair's two clips on every head but the changed
    component's, averaged over pairs and those heads, summed over the streams; 0 without pairs."""
    first = next(iter(logits.values()))[0]
    if len(pairs) == 0:
        return first.new_zeros(()).float()
    a, b, changed = pairs[:, 0], pairs[:, 1], pairs[:, 2]
    total = first.new_zeros(()).float()
    for heads in logits.values():
        per_head = []
        for h, lg in enumerate(heads):
            la, lb = torch.log_softmax(lg[a].float(), 1), torch.log_softmax(lg[b].float(), 1)
            kl = 0.5 * ((la.exp() * (la - lb)).sum(1) + (lb.exp() * (lb - la)).sum(1))
            per_head.append(kl * (changed != h))
        total = total + torch.stack(per_head).sum() / (len(pairs) * (len(heads) - 1))
    return total
