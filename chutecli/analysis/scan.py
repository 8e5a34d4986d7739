"""Where a simulation and its recordings part: a scan over runs of adjacent bins.

Within each compared sequence (one zone and quantity of one operating point, bins in
flow order) every contiguous window of bins is scored by the squared mean of its
standardised residuals, :math:`S = (\\sum_{i \\in w} z_i)^2 / |w|` (a :math:`\\chi^2_1`
under the null for one fixed window).  The largest score over all windows of all
sequences is referred to its own null distribution, simulated with independent
standard normal residuals on exactly the same sequence lengths, so the p-value pays for
every window and every zone tried (a scan statistic, [1]_).  A sequence whose bins share
a correlated term (the trajectory centre line's set-up modes, one launch for every
station) has it in its null draws too: residuals :math:`\\varepsilon + U\\eta` with
:math:`\\eta \\sim N(0, I)`.

References
----------
.. [1] Glaz, J., Naus, J., Wallenstein, S. (2001). *Scan Statistics*. Springer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

#: Null draws for the scan's p-value: p below 0.05 is resolved to about +-0.003.
SCAN_DRAWS = 4000


@dataclass(frozen=True)
class Window:
    sequence: int
    start: int  # index of the first bin in the sequence (flow order)
    stop: int  # index one past the last bin
    score: float
    mean_z: float


def best_windows(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scores of every window of ``z`` (standardised residuals in flow order).

    Returns the start index, stop index and score arrays of all windows (i < j).
    """
    z = np.asarray(z, dtype=float)
    n = z.size
    c = np.r_[0.0, np.cumsum(z)]
    i, j = np.triu_indices(n + 1, k=1)
    sums = c[j] - c[i]
    return i, j, sums**2 / (j - i)


def max_score(z: np.ndarray) -> tuple[float, int, int, float]:
    """Largest window score of one sequence, with its window and mean residual."""
    i, j, s = best_windows(z)
    k = int(np.argmax(s))
    z = np.asarray(z, dtype=float)
    return float(s[k]), int(i[k]), int(j[k]), float(np.mean(z[i[k]:j[k]]))


def _null_max_scores(lengths: list[int], draws: int, rng: np.random.Generator,
                     modes: Optional[Sequence[Optional[np.ndarray]]] = None) -> np.ndarray:
    """Largest window score over all sequences, for N(0, 1) residuals (plus each sequence's
    correlated modes ``U`` (bins x k, in units of the bins' sigma) where given)."""
    out = np.zeros(draws)
    modes = list(modes) if modes is not None else [None] * len(lengths)
    for n, u in zip(lengths, modes):
        if n == 0:
            continue
        z = rng.standard_normal((draws, n))
        if u is not None:
            z = z + rng.standard_normal((draws, u.shape[1])) @ u.T
        c = np.concatenate([np.zeros((draws, 1)), np.cumsum(z, axis=1)], axis=1)
        i, j = np.triu_indices(n + 1, k=1)
        s = (c[:, j] - c[:, i]) ** 2 / (j - i)
        out = np.maximum(out, s.max(axis=1))
    return out


def scan(sequences: list[np.ndarray], draws: int = SCAN_DRAWS, seed: int = 20080101,
         modes: Optional[Sequence[Optional[np.ndarray]]] = None) -> tuple[list[Window], float, np.ndarray]:
    """Scan every sequence; the strongest window of each and the family-wise p-value.

    Parameters
    ----------
    sequences : standardised residuals per sequence, each in flow order [-]
    modes : per sequence, None or its correlated modes U (bins x k) in units of the bins' sigma [-]
    draws : null simulations for the p-value
    seed : of the null simulation (fixed: the same data always give the same p-value)

    Returns
    -------
    windows : the strongest window of each non-empty sequence
    p_value : P(max score under the null >= the observed max score), over all sequences
    null_scores : the simulated null maxima (to give each window its own p-value)
    """
    rng = np.random.default_rng(seed)
    windows = []
    for k, z in enumerate(sequences):
        if len(z) == 0:
            continue
        score, i, j, mean = max_score(z)
        windows.append(Window(k, i, j, score, mean))
    null = _null_max_scores([len(z) for z in sequences], draws, rng, modes)
    observed = max((w.score for w in windows), default=0.0)
    p = (1 + int(np.sum(null >= observed))) / (draws + 1)
    return windows, p, null


def window_p_value(score: float, null_scores: np.ndarray) -> float:
    """Family-wise p-value of one window's score against the scan's null maxima."""
    return (1 + int(np.sum(null_scores >= score))) / (null_scores.size + 1)
