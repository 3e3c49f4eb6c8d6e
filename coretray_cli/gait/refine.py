"""Defect-driven mesh refinement of the Hermite–Simpson transcription.

A single-swing gait of a slow PS holds its swing leg for seconds and then swings it
through in a few tenths of a second; a uniform mesh that resolves the swing wastes
intervals on the hold, one that does not leaves a large ``local_defect``. As in
Betts' mesh refinement for direct collocation, each interval's defect ``e_k`` (the
state error of re-integrating it from its node to the next) predicts how finely it
must be split: Hermite–Simpson's local error is O(h^5), so cutting interval k into
``n_k`` equal pieces leaves ``e_k / n_k^5``. :func:`refine_mesh` picks the ``n_k``
greedily (always splitting the interval with the largest predicted error) until every
prediction is below ``safety * tol``; the new N is rounded up to a multiple of
``multiple`` (the extra splits go to the worst intervals too), so a sweep needs only a
few NLP sizes, each built once. :meth:`~coretray_cli.gait.collocation.Transcription.interpolate`
carries a solution onto the new mesh through the transcription's own interpolants
(cubic Hermite states, quadratic inputs), the warm start of the next solve.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

from coretray_cli.gait.defaults import DEFAULT_DEFECT_TOL, MAX_INTERVALS

#: Most refinement rounds after the first solve.
MAX_ROUNDS = 3
#: Refined meshes have a multiple of this many intervals (limits the NLP sizes built).
INTERVAL_MULTIPLE = 64
#: Target of a split interval's predicted defect, as a share of the tolerance.
SAFETY = 0.25


@dataclass(frozen=True)
class MeshRefinement:
    """When and how far to refine: ``tol`` of local_defect (state units; 0 disables),
    at most ``max_intervals`` intervals and ``max_rounds`` re-solves per gait."""

    tol: float = DEFAULT_DEFECT_TOL
    max_intervals: int = MAX_INTERVALS
    max_rounds: int = MAX_ROUNDS
    multiple: int = INTERVAL_MULTIPLE
    safety: float = SAFETY

    @property
    def enabled(self) -> bool:
        return self.tol > 0 and self.max_rounds > 0


def refine_mesh(nodes: np.ndarray, defects: np.ndarray, tol: float, *, max_intervals: int = MAX_INTERVALS,
                multiple: int = INTERVAL_MULTIPLE, safety: float = SAFETY, order: int = 5) -> np.ndarray:
    """New node phases: interval k of ``nodes`` cut into ``n_k`` equal pieces.

    ``defects``: per-interval local defect (state units) on ``nodes``; ``n_k`` grows
    greedily on the largest predicted defect ``defects[k] / n_k^order`` (``order`` the
    transcription's local error order, 5 for Hermite-Simpson) until all are at most
    ``safety * tol`` and N is a multiple of ``multiple``, or N reaches ``max_intervals``.
    Returns ``nodes`` unchanged if no interval can be added.
    """
    nodes = np.asarray(nodes, float)
    d = np.asarray(defects, float)
    d = np.where(np.isfinite(d), d, np.finfo(float).max / 1e3)
    N = d.size
    pieces = np.ones(N, int)
    heap = [(-dk, k) for k, dk in enumerate(d)]
    heapq.heapify(heap)
    total = N
    target = safety * tol
    while total < max_intervals:
        worst, k = -heap[0][0], heap[0][1]
        if worst <= target and (total == N or total % multiple == 0):
            break
        heapq.heapreplace(heap, (-d[k] / (pieces[k] + 1) ** order, k))
        pieces[k] += 1
        total += 1
    if total == N:
        return nodes
    out = [0.0]
    for k in range(N):
        out.extend(np.linspace(nodes[k], nodes[k + 1], pieces[k] + 1)[1:])
    out = np.array(out)
    out[-1] = 1.0
    return out
