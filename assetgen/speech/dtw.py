"""Dynamic time warping inside a band: the path between two feature sequences, linear in their length.

``dtw_band`` solves one band of cells row by row in a few numpy calls; ``multiscale_path`` finds the band
coarse to fine (a full DTW on frames averaged down to ``COARSEST_FRAMES``, then at each finer level a band
around the projected path), so a 10-minute take costs time and memory linear in its length.
"""
from __future__ import annotations

import numpy as np

COARSEST_FRAMES = 300  # the multiscale search runs a full DTW once both sides are this short


def _band_costs(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, offsets: np.ndarray,
                block: int = 64) -> np.ndarray:
    """Euclidean distance of each band cell's two frames: a dense product per block of rows, then the
    block's band cells picked out of it."""
    a_sq, b_sq = (a ** 2).sum(axis=1), (b ** 2).sum(axis=1)
    out = np.empty(int(offsets[-1]))
    for i0 in range(0, len(lo), block):
        i1 = min(i0 + block, len(lo))
        c0, c1 = int(lo[i0]), int(hi[i1 - 1])
        dense = a_sq[i0:i1, None] + b_sq[None, c0:c1] - 2.0 * (a[i0:i1] @ b[c0:c1].T)
        widths = hi[i0:i1] - lo[i0:i1]
        rows = np.repeat(np.arange(i1 - i0), widths)
        cols = np.arange(offsets[i0], offsets[i1]) - np.repeat(offsets[i0:i1] - lo[i0:i1], widths) - c0
        out[offsets[i0]:offsets[i1]] = dense[rows, cols]
    return np.sqrt(np.maximum(out, 0.0))


def dtw_band(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray,
             diagonal_weight: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Warping path from (0, 0) to (len(a)-1, len(b)-1) inside a band of columns ``lo[i]:hi[i]`` per row.

    Steps: diagonal (weight ``diagonal_weight``), down and right (weight 1). Each row is solved in a few
    numpy calls: the right-moves within a row are a running minimum of (entry cost - prefix sum). Work
    and memory are linear in the number of band cells (one byte per cell is kept for the way back).
    """
    offsets = np.concatenate([[0], np.cumsum(hi - lo)])
    cost = _band_costs(a, b, lo, hi, offsets)
    moves = np.empty(len(cost), dtype=np.int8)  # 0 diagonal, 1 down, 2 or 3 right
    # the previous row's totals by column, shifted by one so index 0 is column -1 (the start sentinel)
    previous = np.full(len(b) + 1, np.inf)
    previous[0] = 0.0
    for i in range(len(lo)):
        l, h, o0, o1 = int(lo[i]), int(hi[i]), offsets[i], offsets[i + 1]
        c = cost[o0:o1]
        diag, down = previous[l:h] + diagonal_weight * c, previous[l + 1:h + 1] + c
        entry = np.minimum(diag, down)
        prefix = np.cumsum(c)
        shifted = entry - prefix
        best = np.minimum.accumulate(shifted)
        moves[o0:o1] = (best < shifted) * 2 + (diag > down)
        previous[l + 1:h + 1] = prefix + best
        previous[l] = np.inf  # column l-1 is outside this row: the next row must not step from it
    return _backtrack(moves, offsets, lo, hi)


def _backtrack(moves: np.ndarray, offsets: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The path back from the last cell along the stored moves."""
    i, j = len(lo) - 1, int(hi[-1]) - 1
    rows, cols = [i], [j]
    offsets, lo = offsets.tolist(), lo.tolist()
    while i > 0 or j > 0:
        move = moves[offsets[i] + j - lo[i]]
        if move >= 2:
            j -= 1
        elif move == 1:
            i -= 1
        else:
            i -= 1
            j -= 1
        rows.append(i)
        cols.append(j)
    return np.array(rows[::-1]), np.array(cols[::-1])


def diagonal_band(n: int, m: int, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Sakoe-Chiba band: columns within ``radius`` of the straight line from (0, 0) to (n-1, m-1)."""
    centre = np.arange(n) * (m - 1) / max(n - 1, 1)
    lo = np.clip(np.floor(centre - radius), 0, m - 1).astype(np.int64)
    hi = np.clip(np.ceil(centre + radius) + 1, 1, m).astype(np.int64)
    lo[0], hi[-1] = 0, m
    return lo, hi


def band_around_path(rows: np.ndarray, cols: np.ndarray, n: int, m: int, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """The band at twice the resolution of a path (rows, cols), widened by ``radius`` columns."""
    lo = np.full(n, m, dtype=np.int64)
    hi = np.zeros(n, dtype=np.int64)
    for r in (0, 1):
        fine_rows = np.minimum(2 * rows + r, n - 1)
        np.minimum.at(lo, fine_rows, 2 * cols)
        np.maximum.at(hi, fine_rows, np.minimum(2 * cols + 2, m))
    lo, hi = np.clip(lo - radius, 0, m - 1), np.clip(hi + radius, 1, m)  # still non-decreasing, as the path is
    lo[0], hi[-1] = 0, m
    return lo, hi


def halve(x: np.ndarray) -> np.ndarray:
    """Average consecutive frame pairs (an odd last frame is kept)."""
    even = x[: len(x) // 2 * 2].reshape(-1, 2, x.shape[1]).mean(axis=1)
    return np.vstack([even, x[-1:]]) if len(x) % 2 else even


def multiscale_path(a: np.ndarray, b: np.ndarray, radius: int, diagonal_weight: float) -> tuple[np.ndarray, np.ndarray]:
    """DTW path found coarse to fine: a full DTW on frames averaged down to COARSEST_FRAMES, then at each
    finer level a band of ``radius`` columns around the projected path. Work and memory are linear in length."""
    if len(a) <= COARSEST_FRAMES or len(b) <= COARSEST_FRAMES:
        lo, hi = np.zeros(len(a), dtype=np.int64), np.full(len(a), len(b), dtype=np.int64)
        return dtw_band(a, b, lo, hi, diagonal_weight)
    rows, cols = multiscale_path(halve(a), halve(b), radius, diagonal_weight)
    lo, hi = band_around_path(rows, cols, len(a), len(b), radius)
    return dtw_band(a, b, lo, hi, diagonal_weight)


def path_cost(a: np.ndarray, b: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> float:
    """Mean distance of the frames the path pairs."""
    return float(np.linalg.norm(a[rows] - b[cols], axis=1).mean())
