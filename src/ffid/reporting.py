"""Writing case-study results: figures (PNG), tables (Markdown, JSON)."""

from __future__ import annotations

import os
from pathlib import Path

from ffid._io import atomic_savefig, atomic_write_json, atomic_write_text
from ffid.cases import Case1Study, case1_true_frequency_response
from ffid.plotting import plot_case1_bode, plot_case1_fit, plot_case1_impulse

__all__ = ["case1_markdown", "write_case1"]


def case1_markdown(study: Case1Study) -> str:
    """The Case I results table in Markdown."""
    s = study.setup
    lines = [
        "# Case I: non-causal fourth-order inverse system (paper section VI-A)",
        "",
        f"Ts = {s.dt} s, N = {s.n_samples}, n_ac = {s.n_ac}, n_c = {s.n_c}, "
        f"sigma^2 = {s.noise_variance}, sigma_y^2 = {s.input_variance}; "
        f"{study.runs} Monte Carlo runs, seed {study.seed} (run i uses default_rng([seed, i])).",
        "",
        "Squared error = ||theta_hat - theta0||_2^2 and "
        "fit% = 100 (1 - ||theta_hat - theta0||_2 / ||theta0||_2), theta0 the true response on the window.",
        "",
        "| estimator | mean sq. error | median sq. error | mean fit % | median fit % |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, row in study.summary().items():
        lines.append(
            f"| {name} | {row['mean_sq_error']:.4g} | {row['median_sq_error']:.4g} | "
            f"{row['mean_fit_percent']:.2f} | {row['median_fit_percent']:.2f} |"
        )
    lines.append("")
    return "\n".join(lines)


def write_case1(study: Case1Study, out: str | os.PathLike[str]) -> list[Path]:
    """Write Figures 4 and 5 analogues, a fit box plot, and the results table.

    Returns the paths written: ``fig4_impulse.png``, ``fig5_bode.png``,
    ``fit_boxplot.png``, ``results.md``, ``results.json`` in `out`.
    """
    out = Path(out)
    written = [
        atomic_savefig(plot_case1_impulse(study), out / "fig4_impulse.png"),
        atomic_savefig(
            plot_case1_bode(study, lambda w: case1_true_frequency_response(w, study.setup)),
            out / "fig5_bode.png",
        ),
        atomic_savefig(plot_case1_fit(study), out / "fit_boxplot.png"),
        atomic_write_text(out / "results.md", case1_markdown(study)),
        atomic_write_json(out / "results.json", study.to_dict()),
    ]
    return written
