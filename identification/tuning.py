"""Tuning the rows of the regularized VAR: kernel designs, starts, delay and window profiles.

Every row's prior is tuned by maximizing its marginal likelihood times the hyperprior
(:mod:`pilotid.identification.evidence`); this module decides *which* problems are solved:

- **Designs** (:func:`design_kernels`): ``"tc-dc"`` (TC on the other channels' lags and on
  the inputs, DC on the row's own lags) or one kernel everywhere.
- **Starts**: each block's scale from a short least-squares fit of the row
  (:data:`START_LAGS`; with a hyperprior, no lower than :data:`START_SPREADS` of its
  standard deviations below the row's mean), the own lags with alternating correlation,
  the other channels decaying within a sample or two, where the optimum typically lies; a
  pilot row's first delay is the one of highest evidence at that start (a row whose short
  regression is singular starts at the fixed prior :data:`START_OWN`,
  :data:`START_OTHER`).
- **Delay** (pilot rows, ``delay="auto"``): the first lag δ of the aircraft inputs, among
  1..:data:`MAX_DELAY`, is profiled: the evidence of every δ is evaluated at the
  hyperparameters of the current optimum (one Cholesky factor each, all δ of all rows
  batched), a δ that beats the optimum there is re-optimized from it, until none does
  (re-optimizing can only raise a candidate's evidence).
- **Window** (aircraft rows): the row's lags W, among :data:`MIN_WINDOW`, every
  :data:`WINDOW_STEP` lags, and the lag window L, profiled the same way from
  :data:`START_WINDOW` (the same regression rows for every W, so their evidences compare).
  On configuration II the evidence of the heading and bank rows rises with W up to L at
  6000-12000 samples (by 60-300 units from 20 to 30 lags) and is highest near 20 at 1200.
  Pilot rows take :data:`PILOT_WINDOW` lags: their evidence was the same within 0.2 for
  every window from 15 to 30 on every record examined (30 records at 1200, 6000, 12000:
  the kernels shrink the further lags to nothing), and their errors too.
- **Averaging**: the delays within :data:`DELAY_MARGIN` ABIC units of the best at its
  hyperparameters are kept as candidates (their posteriors at those hyperparameters) and
  averaged with the optimized ones by ``exp(-ABIC/2)``.

Problems of one window share one column universe and are solved as one
:class:`~pilotid.identification.evidence.RowBatch`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pilotid.identification.evidence import LOG_2PI_1, RowBatch, RowFit, optimize
from pilotid.identification.kernels import KERNELS, Kernel, get_kernel

__all__ = [
    "DELAY_MARGIN",
    "MAX_DELAY",
    "MIN_WEIGHT",
    "MIN_WINDOW",
    "PILOT_WINDOW",
    "ROW_DESIGNS",
    "START_FLOOR",
    "START_LAGS",
    "START_OTHER",
    "START_OWN",
    "START_SPREADS",
    "START_TAU",
    "START_WINDOW",
    "WINDOW_STEP",
    "Candidate",
    "Tuner",
    "design_kernels",
]

ROW_DESIGNS: tuple[str, ...] = ("tc-dc", *KERNELS)
"""Kernel designs of a row: ``"tc-dc"`` (TC on other channels' lags and on inputs, DC on
the row's own lags) or one kernel everywhere."""

MAX_DELAY = 10
"""Largest delay searched by ``delay="auto"``, samples (0.52 s at dt = 0.052 s)."""

DELAY_MARGIN = 14.0
"""ABIC units (at the optimum's hyperparameters) within which a delay is averaged: a
candidate 14 units behind has weight ``e^-7`` ≈ 1e-3 (:data:`MIN_WEIGHT`)."""

MIN_WEIGHT = 1e-3
"""Smallest model-averaging weight kept (weights are renormalized over those kept)."""

MIN_WINDOW = 15
"""Shortest window an aircraft row may take, lags (0.78 s at dt = 0.052 s)."""

WINDOW_STEP = 5
"""Spacing of the candidate windows, lags."""

START_WINDOW = 20
"""Window an aircraft row is first optimized at (then the evidence moves it)."""

PILOT_WINDOW = 15
"""Lags of a pilot row (at most the lag window; see the module docstring)."""

START_OWN = (1.0, 2.0, -0.5)
"""Fixed prior of a row's own lags: ``log(λ σ²)`` (standardized), τ (samples) and, for
DC, ρ; with :data:`START_OTHER`, the start of a row whose short least-squares regression
(:data:`START_LAGS`) is singular."""

START_OTHER = (-3.0, 0.7)
"""Fixed prior of the other channels' and the inputs' lags: ``log(λ σ²)`` and τ."""

START_LAGS = 8
"""Lags of the short least-squares fit that scales the optimizer's start.

Each block's ``λ σ²`` starts at the mean square of its coefficients in a least-squares
regression of the row on the first 8 lags of every block, τ at 1 sample for the row's own
lags and 0.7 for the others, ρ at -0.5.  On configuration II (10 records per length,
seeds not used by the benchmarks) the factorizations per record fell from 46.0 (the fixed
prior) to 38.5 at 600 samples, 44.5 to 33.1 at 1200 and 49.4 to 38.2 at 12000; the optima
were the same (coefficients within 1 %) on 25 of the 30 records, and the total ABIC of
the rows equal or lower on all 30 (by up to 4.1 units: the evidence has several local
optima, and this start reaches the better one more often).

A pilot row's first delay is chosen at this start too (it was chosen at the fixed prior,
whose best delay, 1 or 2 samples, the optimum then left for 3 or 4, at the cost of a
second optimization): the batched evaluations per record fell by 27 % at 600 samples,
25 % at 1200 and 15 % at 6000 (16, 16 and 4 records of the lateral example process); 13
of the 140 rows ended at another optimum, 8 of them of higher evidence, 5 lower (by up
to 10.4 units), the total ABIC 4.6 and 9.8 units lower at 600 and 1200; on the 60-seed
accuracy benchmark (600, 1200, 12000 samples) every loop's median error moved within its
bootstrap interval (δw/φ 1.38 → 1.41, 0.68 → 0.64, 0.41 → 0.40 dB; δw/β 6.10 → 5.71,
3.87 → 3.66, 1.83 → 1.99)."""

START_TAU = (1.0, 0.7)
"""τ (samples) of the optimizer's start: own lags, other blocks (:data:`START_LAGS`)."""

START_FLOOR = 1e-6
"""Smallest starting ``λ σ²`` (a block whose short least-squares coefficients vanish)."""

START_SPREADS = 2.0
"""With a hyperprior, no starting ``log λ`` lies more than this many of its standard
deviations below the row's mean starting ``log λ``.

The short least-squares coefficients of a weak block are tiny (``log λ`` 5-7 below the
others on the lateral example process), but the hyperprior ties every block's scale to the row's
common value, and at the optimum such blocks sit 1-2 standard deviations below it: raised
to 2 below, the start saved 3 % of the batched evaluations at 600 samples, 5 % at 1200
and 11 % at 6000 (16, 16 and 4 records of the lateral example process), every row's
evidence equal or higher (by up to 9.6 units on one 600-sample record)."""

BATCH_SPREAD = 0
"""Problems whose windows differ by at most this many lags are solved in one batch.

0: one batch per window.  With 5, a pilot row's 15 lags were padded to the aircraft rows'
20 in the first optimization, and the wheel row, which takes the most Newton steps, went
on alone at the padded size: one batch per window was 4 % faster (43.5-45.2 against
44.4-47.8 ms per record, 12 records of 1200 samples of the lateral example process,
four alternating runs; identical results)."""

MAX_ROUNDS = 12
"""Profile rounds at most (a delay or window moves once or twice in practice)."""

Key = tuple[int, str, int, int]
"""A problem: (row, design, delay, window)."""


@dataclass(frozen=True)
class Candidate:
    """One candidate prior of a row: its posterior, design, delay, window and weight."""

    fit: RowFit
    design: str
    delay: int
    weight: float
    window: int = 0


def design_kernels(design: str, row: int, n_blocks: int) -> list[Kernel]:
    """The kernel of each block of ``row``: ``"tc-dc"`` gives DC to the row's own lags."""
    if design == "tc-dc":
        tc, dc = get_kernel("tc"), get_kernel("dc")
        return [dc if j == row else tc for j in range(n_blocks)]
    return [get_kernel(design)] * n_blocks


def windows_of(n_lags: int) -> list[int]:
    """Candidate windows of an aircraft row."""
    return sorted({*range(min(MIN_WINDOW, n_lags), n_lags, WINDOW_STEP), n_lags})


class Tuner:
    """The problems of one model's rows, built on demand and solved in batches by window.

    Parameters
    ----------
    gram, cross, yy, n_rows
        The standardized regression (``cross`` (d, M), ``yy`` (d,)).
    d, m : int
        Modelled channels and known inputs.
    n_lags : int
        Lag window L (the regression's columns hold L lags of everything).
    n_pilot : int
    spread : float or None
        Hyperprior spread.
    noise : array, shape (d,)
        A rough noise variance of each row (standardized), for the starts.
    """

    def __init__(self, gram: NDArray[np.float64], cross: NDArray[np.float64],
                 yy: NDArray[np.float64], n_rows: int, *, d: int, m: int, n_lags: int,
                 n_pilot: int, spread: float | None, noise: NDArray[np.float64]) -> None:
        self.gram, self.cross, self.yy, self.n_rows = gram, cross, yy, int(n_rows)
        self.d, self.m, self.n_lags, self.n_pilot = d, m, n_lags, n_pilot
        self.c = d + m
        self.spread = spread
        self.noise = np.asarray(noise, dtype=float)
        self.slots = 1 + max(k.n_coordinates for k in (get_kernel(n) for n in KERNELS))
        self._universes: dict[int, tuple[NDArray[np.float64], ...]] = {}
        self._short: NDArray[np.float64] | None = None

    # -- problems -------------------------------------------------------------------------
    def columns(self, window: int) -> NDArray[np.intp]:
        """Universe of a window: every block's lags (outputs 1..W, inputs 0..W-1)."""
        return np.array([j * self.n_lags + np.arange(window) for j in range(self.c)])

    def first(self, row: int, delay: int) -> NDArray[np.intp]:
        """Leading lags each block leaves out: ``delay - 1`` for a pilot row's aircraft."""
        out = np.zeros(self.c, dtype=np.intp)
        if row < self.n_pilot:
            out[self.n_pilot:self.d] = int(delay) - 1
        return out

    def batch(self, keys: Sequence[Key]) -> RowBatch:
        """The batch of ``keys`` on the universe of their longest window (a shorter window
        leaves its trailing lags out), on that universe's shared data factor."""
        window = max(k[3] for k in keys)
        if window not in self._universes:
            self._universes[window] = RowBatch.universe(self.gram, self.cross, self.yy,
                                                        self.columns(window))
        g, r, c, r2, b = self._universes[window]
        rows = np.array([k[0] for k in keys])
        return RowBatch(self.gram, self.cross[rows], self.yy[rows], self.n_rows,
                        self.columns(window), np.array([self.first(k[0], k[2]) for k in keys]),
                        [design_kernels(k[1], k[0], self.c) for k in keys],
                        data=(g, r, c[rows], r2[rows], b[rows]),
                        last=np.array([[k[3]] * self.c for k in keys]), slots=self.slots)

    def _short_least_squares(self) -> NDArray[np.float64] | None:
        """Least-squares coefficients (d, c, :data:`START_LAGS`) of every row on the first
        lags of every block (None where the regression is singular)."""
        if self._short is None:
            lags = min(START_LAGS, self.n_lags)
            cols = np.concatenate([j * self.n_lags + np.arange(lags) for j in range(self.c)])
            g = self.gram[np.ix_(cols, cols)]
            g = g + 1e-10 * np.trace(g) / cols.size * np.eye(cols.size)
            try:
                th = np.linalg.solve(g, self.cross[:, cols].T).T
            except np.linalg.LinAlgError:
                th = np.full((self.d, cols.size), np.nan)
            self._short = th.reshape(self.d, self.c, lags)
        return self._short if np.all(np.isfinite(self._short)) else None

    def start(self, row: int, design: str, scaled: bool = False) -> NDArray[np.float64]:
        """Starting free coordinates ``[slots (c P), μ]`` of a row and design.

        ``scaled=False``: the fixed prior (:data:`START_OWN`, :data:`START_OTHER`);
        ``True``: scales from a short least-squares fit (:data:`START_LAGS`).
        """
        kernels = design_kernels(design, row, self.c)
        slots = np.zeros((self.c, self.slots))
        short = self._short_least_squares() if scaled else None
        for j, k in enumerate(kernels):
            own = j == row
            log_scale, tau = (START_OWN[:2] if own else START_OTHER)
            if short is not None:
                log_scale = math.log(max(float(np.mean(short[row, j] ** 2)), START_FLOOR))
                tau = START_TAU[0] if own else START_TAU[1]
            slots[j, 0] = log_scale - math.log(self.noise[row]) + math.log(k.scale_from_tc())
            coords = k.from_tc(np.array([math.log(tau)]))[0]
            if own and "atanh_rho" in k.coordinates:
                coords[k.coordinates.index("atanh_rho")] = math.atanh(START_OWN[2])
            slots[j, 1:1 + k.n_coordinates] = coords
        if short is not None and self.spread is not None:
            floor = float(slots[:, 0].mean()) - START_SPREADS * self.spread
            slots[:, 0] = np.maximum(slots[:, 0], floor)
        return np.concatenate([slots.ravel(), [float(slots[:, 0].mean())]])

    # -- batched work ----------------------------------------------------------------------
    def _by_window(self, keys: Sequence[Key]) -> dict[int, list[int]]:
        """Problems grouped into batches: one batch unless the windows differ by more
        than :data:`BATCH_SPREAD` lags (a padded universe costs more arithmetic)."""
        groups: dict[int, list[int]] = {}
        for pos, k in enumerate(keys):
            home = next((w for w in groups if abs(w - k[3]) <= BATCH_SPREAD), k[3])
            groups.setdefault(home, []).append(pos)
        return groups

    def optimize(self, keys: Sequence[Key], starts: Sequence[NDArray[np.float64]]
                 ) -> list[RowFit]:
        """Optimize every problem from its start (batched by window)."""
        out: list[RowFit | None] = [None] * len(keys)
        for pos in self._by_window(keys).values():
            batch = self.batch([keys[p] for p in pos])
            fits = optimize(batch, np.stack([starts[p] for p in pos]), self.spread,
                            [keys[p][1] for p in pos])
            for p, f in zip(pos, fits, strict=True):
                out[p] = f
        return [f for f in out if f is not None]

    def objectives(self, keys: Sequence[Key], points: Sequence[NDArray[np.float64]]
                   ) -> NDArray[np.float64]:
        """``-2 log ML`` of every problem at the free coordinates ``points`` (one factor
        each)."""
        out = np.empty(len(keys))
        for pos in self._by_window(keys).values():
            batch = self.batch([keys[p] for p in pos])
            slots = np.stack([points[p][:-1].reshape(self.c, self.slots) for p in pos])
            out[pos] = batch.factor(slots, order=0)["value"]
        return out + self.n_rows * LOG_2PI_1

    def criteria(self, keys: Sequence[Key], fits: Sequence[RowFit]) -> NDArray[np.float64]:
        """ABIC of every problem at the hyperparameters of the matching fit (one factor each)."""
        return self.objectives(keys, [f.free for f in fits]) + np.array(
            [f.penalty + 2.0 * f.n_free for f in fits])

    def posteriors(self, keys: Sequence[Key], fits: Sequence[RowFit]) -> list[RowFit]:
        """The posterior of every problem at the hyperparameters of the matching fit."""
        out: list[RowFit | None] = [None] * len(keys)
        for pos in self._by_window(keys).values():
            batch = self.batch([keys[p] for p in pos])
            slots = np.stack([fits[p].free[:-1].reshape(self.c, self.slots) for p in pos])
            f = batch.factor(slots, order=0)
            posts = batch.fits(
                f, [keys[p][1] for p in pos], n_free=[fits[p].n_free for p in pos],
                penalty=np.array([fits[p].penalty for p in pos]),
                free=np.stack([fits[p].free for p in pos]),
                hessian=np.stack([fits[p].hessian for p in pos]),
                converged=np.array([fits[p].converged for p in pos]))
            for p, r in zip(pos, posts, strict=True):
                out[p] = r
        return [f for f in out if f is not None]

    # -- the profile ---------------------------------------------------------------------
    def tune(self, rows: Sequence[int], design: str, delay: int | str
             ) -> list[tuple[list[tuple[RowFit, int, int]], dict[str, float]]]:
        """Tune ``rows`` with one design: per row its candidates (fit, delay, window) at the
        chosen window and the ABIC of every delay evaluated there."""
        search = {i: delay == "auto" and i < self.n_pilot < self.d for i in rows}
        pilot_w = min(PILOT_WINDOW, self.n_lags)
        wins = windows_of(self.n_lags)
        start_w = min(wins, key=lambda w: abs(w - START_WINDOW))
        delays = list(range(1, min(MAX_DELAY, pilot_w) + 1))
        window = {i: pilot_w if i < self.n_pilot else start_w for i in rows}
        options = {i: [pilot_w] if i < self.n_pilot else wins for i in rows}
        fixed = {i: 1 if (delay == "auto" or i >= self.n_pilot) else int(delay) for i in rows}
        starts = {i: self.start(i, design, scaled=True) for i in rows}
        # first delay: the highest evidence at the optimizer's start
        first = dict(fixed)
        probe = [(i, design, k, window[i]) for i in rows if search[i] for k in delays]
        if probe:
            values = self.objectives(probe, [starts[k[0]] for k in probe])
            for i in rows:
                if search[i]:
                    sel = [v for k, v in zip(probe, values, strict=True) if k[0] == i]
                    first[i] = delays[int(np.argmin(sel))]
        keys = [(i, design, first[i], window[i]) for i in rows]
        done: dict[int, dict[tuple[int, int], RowFit]] = {i: {} for i in rows}
        for k, f in zip(keys, self.optimize(keys, [starts[i] for i in rows]), strict=True):
            done[k[0]][(k[2], k[3])] = f
        scanned: dict[int, dict[tuple[int, int], float]] = {i: {} for i in rows}
        # a probe's value depends only on its problem and the hyperparameters it is
        # evaluated at: kept while a row's optimum stays, and when it moves to another
        # window without changing them (a window move that converges at once)
        evaluated: dict[tuple[int, tuple[int, int]], tuple[bytes, float]] = {}
        for _ in range(MAX_ROUNDS):
            probe, against = [], []
            for i in rows:
                best = min(done[i], key=lambda k: done[i][k].criterion)
                scanned[i] = {}
                at = done[i][best].free.tobytes()
                cand = [(k, best[1]) for k in delays] if search[i] else []
                cand += [(best[0], w) for w in options[i]]
                for key in dict.fromkeys(cand):
                    if key in done[i]:
                        continue
                    known = evaluated.get((i, key))
                    if known is not None and known[0] == at:
                        scanned[i][key] = known[1]
                    else:
                        probe.append((i, design, *key))
                        against.append(done[i][best])
            values = self.criteria(probe, against) if probe else []
            for k, f, v in zip(probe, against, values, strict=True):
                scanned[k[0]][(k[2], k[3])] = v
                evaluated[(k[0], (k[2], k[3]))] = (f.free.tobytes(), float(v))
            moves, move_starts = [], []
            for i in rows:
                if scanned[i]:      # only problems not optimized yet
                    k, v = min(scanned[i].items(), key=lambda kv: kv[1])
                    best = min(done[i].values(), key=lambda f: f.criterion)
                    if v < best.criterion:
                        moves.append((i, design, *k))
                        move_starts.append(best.free)
            if not moves:
                break
            for k, f in zip(moves, self.optimize(moves, move_starts), strict=True):
                done[k[0]][(k[2], k[3])] = f
        out = []
        for i in rows:
            best_key = min(done[i], key=lambda k: done[i][k].criterion)
            best = done[i][best_key]
            at_window = {k: f for k, f in done[i].items() if k[1] == best_key[1]}
            close = []
            if search[i]:
                for k in delays:
                    key = (k, best_key[1])
                    if key in at_window:
                        continue
                    v = scanned[i].get(key)
                    if v is not None and v - best.criterion < DELAY_MARGIN:
                        close.append((key, v))
            posts = self.posteriors([(i, design, *key) for key, _ in close],
                                    [best] * len(close)) if close else []
            cands = [(f, k[0], k[1]) for k, f in at_window.items()]
            abic = {str(k[0]): f.criterion for k, f in at_window.items()}
            for (key, v), post in zip(close, posts, strict=True):
                cands.append((post, key[0], key[1]))
                abic[str(key[0])] = v
            out.append((cands, dict(sorted(abic.items(), key=lambda kv: int(kv[0])))))
        return out


def average(pool: list[tuple[RowFit, str, int, int]]) -> list[Candidate]:
    """Weights ``∝ exp(-ABIC/2)`` (uniform prior), best first, negligible ones dropped.

    A candidate evaluated at another's hyperparameters enters with that ABIC (a lower
    bound of its evidence)."""
    abic = np.array([f.criterion if f.objective else math.inf for f, _, _, _ in pool])
    w = np.exp(-0.5 * (abic - abic.min()))
    w /= w.sum()
    keep = [i for i in np.argsort(abic) if w[i] >= MIN_WEIGHT]
    total = float(w[keep].sum())
    return [Candidate(pool[i][0], pool[i][1], pool[i][2], float(w[i] / total), pool[i][3])
            for i in keep]
