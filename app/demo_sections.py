"""Sections of the demo report for the capabilities beyond the paper's six runs.

Each function adds one short section to a :class:`pilotid.core.report.Report` (what and
why in a sentence, a table and/or a figure) from the results of
:mod:`pilotid.demo_studies` or of the demo's own runs: Table 4 beside the paper's (its
numbers for ``summary.json``: :func:`table4_summary`), the "identified vs true" tables
with the regularized method beside least squares, the forced approach.  The pilot-model
sections are in :mod:`pilotid.demo_model_sections`.  Accuracy across seeds is always a
median with its range and the number of seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from pilotid.core import vocabulary as vocab

__all__ = [
    "error_header",
    "error_rows",
    "forced_section",
    "regularized_figure",
    "spread",
    "symbol_key",
    "table4_section",
    "table4_summary",
]

_PAIRS = (("phi_psi", 2, 3), ("phi_beta", 2, 4), ("psi_beta", 3, 4))
"""Table 4's aircraft-block entries the pattern checks: name, row, column."""


def symbol_key(key: str) -> str:
    """``"delta_w/psi"`` → ``"δw/ψ"``."""
    return "/".join(vocab.SYMBOLS.get(part, part) for part in key.split("/"))


def spread(values: Any, fmt: str = ".2f") -> str:
    """``median [min–max]`` of one value per seed."""
    v = np.asarray(values, dtype=float)
    return f"{np.median(v):{fmt}} [{v.min():{fmt}}–{v.max():{fmt}}]"


def seeds_text(seeds: Sequence[int]) -> str:
    """``"3 seeds (0–2)"``."""
    return (f"{len(seeds)} seeds ({seeds[0]}–{seeds[-1]})" if len(seeds) > 1
            else f"1 seed ({seeds[0]})")


# ----------------------------------------------------------------------------- Table 4
def table4_summary(results: Any) -> dict[str, Any]:
    """Our normalized noise covariance beside Table 4's, with the pattern's verdict."""
    from pilotid.experiments.paper import TABLE4, TABLE4_CHANNELS, table4_pattern

    if tuple(results.channels) != TABLE4_CHANNELS:
        raise ValueError(f"channels {results.channels} are not Table 4's {TABLE4_CHANNELS}")
    eps = np.asarray(results.noise_correlation, dtype=float)
    pattern = table4_pattern(eps)
    return {
        "channels": list(TABLE4_CHANNELS), "ours": eps.tolist(), "paper": TABLE4.tolist(),
        "n_samples": int(results.n_samples),
        "entries": {name: {"ours": float(eps[i, j]), "paper": float(TABLE4[i, j])}
                    for name, i, j in _PAIRS},
        "pattern": {"pilot_aircraft": pattern.pilot_aircraft, "phi_psi": pattern.phi_psi,
                    "phi_beta": pattern.phi_beta, "psi_beta": pattern.psi_beta,
                    "matches": pattern.matches},
    }


def table4_section(r: Any, results: Any, n_runs: int) -> None:
    """Table 4, ours (the pooled configuration II run) beside the paper's."""
    from pilotid.experiments.paper import TABLE4, TABLE4_CHANNELS

    s = table4_summary(results)
    eps = np.asarray(s["ours"])
    labels = [vocab.SYMBOLS[c] for c in TABLE4_CHANNELS]
    rows = [[labels[i], *(f"{eps[i, j]:+.3f} ({TABLE4[i, j]:+.3f})" for j in range(5))]
            for i in range(5)]
    r.heading("Table 4, ours beside the paper's", level=3)
    r.paragraph(
        f"The normalized noise covariance ε_ij = σ_ij/√(σ_ii σ_jj) of the AR innovations "
        f"(Eq. 7's test) for configuration II, {n_runs} runs pooled ({s['n_samples']} "
        "samples), each entry ours (the paper's Table 4).")
    r.table(["ε", *labels], rows,
            caption="The pilot–aircraft block (upper right, lower left) must be small for "
                    "the structure of Fig. 1.")
    p = s["pattern"]

    def verdict(ok: bool) -> str:
        return "<span class='ok'>holds</span>" if ok else "<span class='bad'>fails</span>"

    checks = [
        ["largest pilot–aircraft |ε|", f"{p['pilot_aircraft']:.3f}",
         f"{np.abs(TABLE4[:2, 2:]).max():.3f}", "≤ 0.2", verdict(p["pilot_aircraft"] <= 0.2)],
        ["|ε(φ,β)|", f"{abs(p['phi_beta']):.3f}", f"{abs(TABLE4[2, 4]):.3f}", "≤ 0.2",
         verdict(abs(p["phi_beta"]) <= 0.2)],
        ["|ε(ψ,β)|", f"{abs(p['psi_beta']):.3f}", f"{abs(TABLE4[3, 4]):.3f}", "≤ 0.3",
         verdict(abs(p["psi_beta"]) <= 0.3)],
        ["|ε(φ,ψ)|", f"{abs(p['phi_psi']):.3f}", f"{abs(TABLE4[2, 3]):.3f}", "0.2 – 0.5",
         verdict(0.2 <= abs(p["phi_psi"]) <= 0.5)],
    ]
    r.table(["Table 4's pattern", "ours", "paper", "bound", "verdict"], checks, raw_cells=True,
            caption="pilotid.experiments.paper.table4_pattern: the pattern "
                    + ("matches." if p["matches"] else "does NOT match."))
    # with ψ negated, which aircraft-block signs are the paper's?
    flip = {"phi_psi": -1.0, "phi_beta": 1.0, "psi_beta": -1.0}
    agree = [name for name, i, j in _PAIRS
             if np.sign(flip[name] * eps[i, j]) == np.sign(TABLE4[i, j])]
    r.paragraph(
        f"Sign of ε(φ,ψ): ours is {eps[2, 3]:+.3f}, the paper's {TABLE4[2, 3]:+.3f}. "
        "The documented reason (README, Sideslip; pilotid.experiments.paper): “Eq. (3) uses "
        "the error-referred Θ_e = −Θ (Eq. 4); negating all three aircraft outputs leaves "
        "every aircraft–aircraft ε as it is (and flips the pilot–aircraft ones), so the sign "
        "is not that convention's. Here φ is positive right wing down and ψ nose right; once "
        "the vane's β_a has told the side gust, what is left of the φ and ψ innovations "
        "comes from the rolling gust (L_p, N_p < 0: roll and yaw of the same sign), which "
        "outweighs the yawing one (L_r > 0 > N_r): ε(φ,ψ) > 0. A heading (or bank) counted "
        "the other way in the paper's records gives its −0.345; with ψ negated all three of "
        "our aircraft-block signs are Table 4's.” In this run, with ψ negated, "
        f"{len(agree)} of 3 signs agree ({', '.join(agree) or 'none'}); an entry near zero "
        "(|ε(φ,β)| is at most 0.012 over 5 seeds in the README's table) has no reliable sign, "
        "which is why the pattern compares magnitudes.", css_class="note")


# ----------------------------------------------------------------------------- forcing
def forced_section(r: Any, forced: Any) -> None:
    """Configuration II with and without a heading command, over seeds."""
    from pilotid.demo_figures import plot_loop_with_and_without
    from pilotid.demo_studies import HEADING_LOOP

    r.heading("Every loop excited: the forced approach")
    lo, hi = forced.band_rad_s
    r.paragraph(
        "Turbulence excites the heading loop mostly through the bank, so the AR method "
        "identifies δw/ψ poorly from turbulence alone. An experimenter's heading command "
        "(a multisine of 1° rms on harmonics of the 62.4 s window that nothing else uses; "
        "pilotid simulate --forcing heading) excites it on its own; the AR method takes it "
        "as a known input of the aircraft rows (ARX). Configuration II, the IFR pilot, "
        f"1200 samples, {seeds_text(forced.seeds)}, each seed flying the same turbulence with "
        "and without the command.")
    rows = []
    for k, key in enumerate(forced.keys):
        u_db, f_db = forced.errors_db["unforced"][:, k], forced.errors_db["forced"][:, k]
        u_deg, f_deg = forced.errors_deg["unforced"][:, k], forced.errors_deg["forced"][:, k]
        rows.append([symbol_key(key), spread(u_db), spread(f_db), spread(u_deg, ".1f"),
                     spread(f_deg, ".1f"), f"{forced.ratio(key):.2f}"])
    r.table(["describing function", "unforced, dB", "heading command, dB", "unforced, deg",
             "heading command, deg", "forced / unforced (median dB)"], rows,
            caption=f"Median over {len(forced.seeds)} seeds [min–max] of each record's median "
                    f"|gain error| and |phase error| over {lo:g}–{hi:g} rad/s (least "
                    "squares, order by AIC).")
    seed = forced.seeds[0]
    r.figure(plot_loop_with_and_without(
        {"turbulence only": forced.example["unforced"],
         "heading command (ARX)": forced.example["forced"]}, HEADING_LOOP,
        title=f"Configuration II, seed {seed}: {symbol_key(HEADING_LOOP)} with and without "
              "a heading command"),
        f"Seed {seed}: the AR estimate of δw/ψ from the same turbulence without and with the "
        "heading command, each with its 90 % band (bootstrap without forcing, the "
        "coefficients' asymptotic law with it), and the truth (dashed).", name="forced-psi")


# ----------------------------------------------------------------------------- by method
_NBSP = "\u00a0"
"""Keeps a cell on one line (the header wraps instead)."""


def _error_cell(e: Any) -> str:
    if e.zero_truth:
        return "truth ≡ 0"
    return f"{e.median_abs_db:.2f} dB / {e.median_abs_deg:.0f}°".replace(" ", _NBSP)


def _band_cell(e: Any) -> str:
    if e.zero_truth or math.isnan(e.coverage_magnitude):
        return ""
    return (f"{100 * e.coverage_magnitude:.0f}/{100 * e.coverage_phase:.0f} % · "
            f"{e.band_width_db:.1f} dB/{e.band_width_deg:.0f}°").replace(" ", _NBSP)


def error_rows(v: Any, regularized: Any = None) -> list[list[str]]:
    """Rows of an "identified vs true" table: per describing function each method's error
    and the AR bands' coverage and width, with a regularized fit's beside least squares."""
    rows = []
    for k, e_ar in enumerate(v.errors["ar"]):
        cells = [e_ar.key, _error_cell(e_ar)]
        if regularized is not None:
            cells.append(_error_cell(regularized.errors["ar"][k]))
        cells += [_error_cell(v.errors[m][k]) for m in ("open-loop", "instrument")]
        cells.append(_band_cell(e_ar))
        if regularized is not None:
            cells.append(_band_cell(regularized.errors["ar"][k]))
        rows.append(cells)
    return rows


def error_header(regularized: bool = False) -> list[str]:
    """The header of :func:`error_rows`."""
    band = "90 % band: coverage gain/phase · median width dB/deg"
    if not regularized:
        return ["describing function", "AR", "open-loop spectral", "instrument (gusts)",
                f"AR {band}"]
    return ["describing function", "AR, least squares", "AR, regularized",
            "open-loop spectral", "instrument (gusts)", f"least squares {band}",
            f"regularized {band}"]


# ----------------------------------------------------------------------------- regularized
def regularized_figure(r: Any, ls: Any, reg: Any) -> None:
    """Least squares and regularized side by side on the same (pooled) records."""
    from pilotid.demo_figures import decade_labels_only
    from pilotid.identification.plots import plot_pilot_frf_comparison

    bands = {k: v.bands for k, v in (("least squares", ls), ("regularized", reg))
             if v.bands is not None}
    r.figure(decade_labels_only(plot_pilot_frf_comparison(
        {"least squares": ls.results, "regularized": reg.results}, bands=bands,
        error_referred=True, omega_range_rad_s=(0.1, 10.0),
        title=f"Configuration II, {ls.n_samples} samples: least squares and regularized")),
        "Both AR methods on the same records, error-referred (−Y_π, as the paper plots), "
        "each with its 90 % band (bootstrap; posterior draws), truth dashed.",
        name="methods-regularized")
    r.paragraph(
        "Least squares remains the default. The rule (README, Identification, “Why least "
        "squares is still the default”): the regularized method becomes the default if, "
        "against the truth, it beats least squares on every channel and record length, keeps "
        "the structure check right and its bands are calibrated (85–95 % coverage of 90 % "
        "bands). Over 20 seeds (benchmarks/identification_accuracy.py) it has the lower "
        "median error on 23 of the 24 channel-lengths, but not on δw/φ at 12000 samples "
        "(0.46 against 0.39 dB), and its 90 % bands of δw/ψ cover the truth at only "
        "72–80 % of the frequencies at 600, 1200, 2400 and 12000 samples (84–88 % at "
        "6000). What limits it "
        "(benchmarks/regularized_bias.py, README “What still limits the regularized "
        "method”): the evidence starts the wheel row's kernels a sample or more before the "
        "pilot's delay, which leaves δw/φ's gain a few tenths of a dB high at 12000 samples; "
        "with the delay known, --delay K removes that bias. What the records allow "
        "(benchmarks/identification_limits.py, README “What the records allow”, 60 seeds): "
        "least squares told the pilot rows' nonzero lags has 0.56× least squares' δw/φ "
        "error at 600 samples and 0.60× at 12000, where the regularized method has 0.74× "
        "and 0.94×; at 1200 samples the regularized method is within 3–24 % of it on the "
        "wheel's loops.", css_class="note")
