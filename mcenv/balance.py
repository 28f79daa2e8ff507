"""Weights that show each motion-code component's values equally often: the dataset's
``--balance components`` draws codes by them and the trainer's balanced sampling draws clips
by them, so both balance the same way."""

from __future__ import annotations

import numpy as np

BALANCE_MODES: tuple[str, ...] = ("none", "components")
"""How clips are drawn: ``none`` (codes uniform, clips in order) or ``components`` (each
component's values about equally often); the dataset's ``--balance`` and the trainer's."""

RAKING_ROUNDS = 500
"""Rounds of iterative proportional fitting: each rescales every component's values to equal
shares; the shares converge geometrically where they can be met and settle at the nearest
feasible ones where not (the dataset card prints the shares reached)."""


def component_weights(components: np.ndarray) -> np.ndarray:
    """Weights (summing to 1) for items whose component values are the rows of ``components``
    (N, k), under which every component that varies shows each of its values equally often as
    far as the items allow: raking from uniform, the weighting nearest to uniform with those
    marginals, so every item keeps a share. Uniform when nothing varies."""
    components = np.asarray(components)
    weights = np.full(len(components), 1.0 / len(components))
    groups = []
    for c in range(components.shape[1]):
        values, inverse = np.unique(components[:, c], return_inverse=True)
        if len(values) > 1:
            groups.append((len(values), inverse))
    for _ in range(RAKING_ROUNDS if groups else 0):
        for k, inverse in groups:
            share = np.bincount(inverse, weights=weights, minlength=k)
            weights = weights / (k * share[inverse])
    return weights / weights.sum()
