"""Every number that README.md's Table I paragraph and the summary of
analysis/results/table1/analysis.md quote, recomputed from the committed trials.

Each check builds the quoted fragment from `data/trials.parquet` (and the real-robot reference)
with plain pandas/scipy, then looks for it in the text: a number edited in the text, or trials
that no longer give it, fail. Not covered here: analysis.md's factor-effect numbers (from the
16-trial sweeps in hypotheses_*/, not from data/) and its timestep section (dt_convergence.csv,
checked by tests/test_committed_results.py).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats as ss

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "analysis" / "results" / "table1"
REAL = ROOT / "analysis" / "reference" / "chen2015_table1_real.csv"
SHAPES = ("circle", "scalene_triangle", "rectangle")
COLUMNS = {  # metric -> (trials column, real mean column, real sd column)
    "time_s": ("time_s", "time_mean_s", "time_sd_s"),
    "path_efficiency": ("path_efficiency", "path_eff_mean", "path_eff_sd"),
    "angular_error_deg": ("angular_error_deg", "ae_mean_deg", "ae_sd_deg"),
}

pytestmark = pytest.mark.skipif(
    not (RESULTS / "data" / "trials.parquet").is_file(), reason="no committed Table I results"
)


def flat(text: str) -> str:
    """Text with line breaks and runs of spaces as one space, so a fragment may wrap."""
    return re.sub(r"\s+", " ", text)


@pytest.fixture(scope="module")
def data():
    trials = pd.read_parquet(RESULTS / "data" / "trials.parquet")
    real = pd.read_csv(REAL, comment="#").set_index("shape")
    return trials, real


def cell(trials, controller, shape, successful=True):
    rows = trials[(trials.controller == controller) & (trials.object_shape == shape)]
    return rows[rows.status == "success"] if successful else rows


def rate(trials, controller, shape):
    rows = cell(trials, controller, shape, successful=False)
    return 100 * (rows.status == "success").sum() / (rows.status != "diverged").sum()


def within(trials, real, controller):
    """The (shape, metric) cells of a controller within 1 real sd."""
    out = []
    for shape in SHAPES:
        ok = cell(trials, controller, shape)
        for metric, (column, mean_col, sd_col) in COLUMNS.items():
            if abs(ok[column].mean() - real.loc[shape, mean_col]) <= real.loc[shape, sd_col]:
                out.append((shape, metric))
    return out


def welch_p(trials, real, controller, shape, metric, successful=True):
    column, mean_col, sd_col = COLUMNS[metric]
    rows = cell(trials, controller, shape, successful)
    x = rows[column].to_numpy(float)
    n_real = real.loc[shape, "successes" if successful else "trials"]
    return ss.ttest_ind_from_stats(
        x.mean(),
        x.std(ddof=1),
        len(x),
        real.loc[shape, mean_col],
        real.loc[shape, sd_col],
        n_real,
        equal_var=False,
    ).pvalue


def fisher_p(trials, real, controller, shape):
    rows = cell(trials, controller, shape, successful=False)
    k, n = (rows.status == "success").sum(), (rows.status != "diverged").sum()
    k2, n2 = real.loc[shape, "successes"], real.loc[shape, "trials"]
    return ss.fisher_exact([[k, n - k], [k2, n2 - k2]]).pvalue


def p2(p: float) -> str:
    """p as quoted: two significant digits, '< 0.0001' below."""
    return "< 0.0001" if p < 1e-4 else f"{p:.2g}"


def readme_paragraph() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index("Table I at 1,000 trials per shape and controller (6,000 trials")
    return flat(text[start : text.index("![Table I comparison]", start)])


def analysis_summary() -> str:
    """analysis.md up to its timestep section: the intro, the verdicts, the factor table and
    the measurements list."""
    text = (RESULTS / "analysis.md").read_text(encoding="utf-8")
    return flat(text[: text.index("**Timestep convergence**")])


def readme_fragments(trials, real) -> list[str]:
    counts = trials.groupby(["controller", "object_shape"]).size()
    assert (counts == 1000).all() and len(trials) == 6000
    c, s = "chen2015", "seed"
    rates = {k: [rate(trials, k, shape) for shape in SHAPES] for k in (c, s)}
    times = [cell(trials, c, shape).time_s.mean() for shape in SHAPES]
    real_t = [real.loc[shape, "time_mean_s"] for shape in SHAPES]
    w = {k: within(trials, real, k) for k in (c, s)}
    assert w[c] == [
        ("scalene_triangle", "path_efficiency"),
        ("rectangle", "path_efficiency"),
        ("rectangle", "angular_error_deg"),
    ]
    cells = [(k, sh, m) for k in (c, s) for sh in SHAPES for m in COLUMNS]
    passing = [x for x in cells if welch_p(trials, real, *x) >= 0.05]
    assert passing == [
        (c, "scalene_triangle", "path_efficiency"),
        (c, "rectangle", "path_efficiency"),
        (s, "circle", "path_efficiency"),
    ]
    missed_within = [(k, sh, m) for k in (c, s) for sh, m in w[k] if (k, sh, m) not in passing]
    assert missed_within == [
        (c, "rectangle", "angular_error_deg"),
        (s, "scalene_triangle", "path_efficiency"),
        (s, "scalene_triangle", "angular_error_deg"),
        (s, "rectangle", "path_efficiency"),
    ]
    fisher = {k: [fisher_p(trials, real, k, shape) for shape in SHAPES] for k in (c, s)}
    assert [p >= 0.05 for p in fisher[c]] == [True, True, False]
    assert [p >= 0.05 for p in fisher[s]] == [False, True, True]
    circle_all = cell(trials, c, "circle", successful=False)
    edge = {"scalene_triangle": 0.12, "rectangle": 0.0675}
    edge_pe = [100 * ((2.4 - edge[sh]) / cell(trials, c, sh).path_length_m).mean() for sh in edge]
    welch_counts = [welch_p(trials, real, *x) for x in passing]
    return [
        f"Table I at {1000:,} trials per shape and controller ({len(trials):,} trials",
        f"`chen2015` succeeds in {rates[c][0]:.1f} / {rates[c][1]:.1f} / {rates[c][2]:.0f} % of "
        "circle / triangle / rectangle trials",
        f"in {times[0]:.0f} / {times[1]:.0f} / {times[2]:.0f} s (real e-pucks: "
        f"{real_t[0]:.0f} / {real_t[1]:.0f} / {real_t[2]:.0f} s)",
        f"with {len(w[c])} of its 9 cells within 1 σ of the real means (triangle and rectangle "
        "path efficiency, rectangle angular error)",
        f"`seed` succeeds in {rates[s][0]:.0f} / {rates[s][1]:.0f} / {rates[s][2]:.0f} %, with "
        f"{len(w[s])} of 9 cells",
        f"(15 trials; {real.loc['scalene_triangle', 'successes']} successes for the triangle and "
        f"the rectangle), **{len(passing)} of the {len(cells)}**",
        f"path efficiency (p = {p2(welch_counts[0])} and {p2(welch_counts[1])}) and `seed`'s "
        f"circle path efficiency (p = {p2(welch_counts[2])})",
        f"The other {len(cells) - len(passing)} fail, among them {len(missed_within)} that are "
        f"within 1 σ: `chen2015`'s rectangle angular error (p = "
        f"{p2(welch_p(trials, real, c, 'rectangle', 'angular_error_deg'))})",
        f"(p = {p2(fisher[c][0])} and {p2(fisher[c][1])}) and fails on the rectangle "
        f"({rates[c][2]:.0f} %, p = {p2(fisher[c][2])}); `seed` fails on the circle "
        f"(p {p2(fisher[s][0])})",
        f"`chen2015`'s circle time then passes, {circle_all.time_s.mean():.0f} s, p = "
        f"{p2(welch_p(trials, real, c, 'circle', 'time_s', successful=False))}",
        f"triangle and rectangle path efficiency, {edge_pe[0]:.1f} and {edge_pe[1]:.1f} %, fail",
    ]


def analysis_fragments(trials, real) -> list[str]:
    c, s = "chen2015", "seed"
    rows = cell(trials, c, "circle", successful=False)
    k, n = (rows.status == "success").sum(), (rows.status != "diverged").sum()
    z = 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    r = {k_: [rate(trials, k_, shape) for shape in SHAPES] for k_ in (c, s)}
    ok = {sh: cell(trials, c, sh) for sh in SHAPES}
    w = {k_: within(trials, real, k_) for k_ in (c, s)}
    assert w[s] == [
        ("circle", "path_efficiency"),
        ("scalene_triangle", "path_efficiency"),
        ("scalene_triangle", "angular_error_deg"),
        ("rectangle", "path_efficiency"),
    ]
    tri, rect = ok["scalene_triangle"], ok["rectangle"]
    rt, rr = real.loc["scalene_triangle"], real.loc["rectangle"]

    def sim_real(sh, metric, fmt_sim, fmt_real, unit):
        column, mean_col, sd_col = COLUMNS[metric]
        scale = 100 if metric == "path_efficiency" else 1
        m = ok[sh][column].mean() * scale
        rm, rs = real.loc[sh, mean_col] * scale, real.loc[sh, sd_col] * scale
        return f"{m:{fmt_sim}}{unit} ({rm:{fmt_real}} ± {rs:{fmt_real}})"

    circle_ae_rate = (ok["circle"].angular_error_deg / ok["circle"].time_s).mean()
    tri_rate = (tri.angular_error_deg / tri.time_s).mean()
    corr = np.corrcoef(tri.time_s, tri.angular_error_deg)[0, 1]
    real_tri_rate = rt.ae_mean_deg / rt.time_mean_s
    return [
        f"From `sweeps/table1.toml`: {1000:,} trials per shape and controller",
        f"It succeeds in {r[c][0]:.1f} % of circle trials (95 % CI "
        f"[{100 * (centre - half):.1f}, {100 * (centre + half):.1f}]), {r[c][1]:.1f} % of triangle "
        f"and {r[c][2]:.0f} % of rectangle trials",
        f"`seed` succeeds in only {r[s][0]:.1f} % of circle trials",
        f"{r[s][1]:.1f} % of triangle and {r[s][2]:.1f} % of rectangle trials",
        f"{len(w[c])} of `chen2015`'s 9 cells lie within 1 σ of the real means",
        f"triangle ({100 * tri.path_efficiency.mean():.1f} vs {100 * rt.path_eff_mean:.1f} ± "
        f"{100 * rt.path_eff_sd:.1f} %) and the rectangle ({100 * rect.path_efficiency.mean():.1f}"
        f" vs {100 * rr.path_eff_mean:.1f} ± {100 * rr.path_eff_sd:.1f} %)",
        f"angular error on the rectangle ({rect.angular_error_deg.mean():.0f}° vs "
        f"{rr.ae_mean_deg:.0f} ± {rr.ae_sd_deg:.0f}°)",
        f"`seed` has {len(w[s])} of 9: path efficiency on all three shapes and angular error on "
        "the triangle",
        f"With {1000:,} trials the simulated means",
        "| circle time | " + sim_real("circle", "time_s", ".0f", ".0f", " s"),
        "| triangle time | " + sim_real("scalene_triangle", "time_s", ".0f", ".0f", " s"),
        "| rectangle time | " + sim_real("rectangle", "time_s", ".0f", ".0f", " s"),
        "| circle path efficiency | " + sim_real("circle", "path_efficiency", ".1f", ".1f", " %"),
        "| circle angular error | " + sim_real("circle", "angular_error_deg", ".0f", ".0f", "°"),
        "| triangle angular error | "
        + sim_real("scalene_triangle", "angular_error_deg", ".0f", ".0f", "°"),
        f"angular error per second of trial is {circle_ae_rate:.2f}° (mean over the successful "
        f"trials) against the real robots' {real.loc['circle', 'ae_mean_deg']:.1f}° / "
        f"{real.loc['circle', 'time_mean_s']:.0f} s = "
        f"{real.loc['circle', 'ae_mean_deg'] / real.loc['circle', 'time_mean_s']:.2f}°",
        f"({tri.angular_error_deg.mean():.0f}° against {rt.ae_mean_deg:.0f}°)",
        f"(correlation {corr:.2f} over the {len(tri)} successful triangle trials)",
        f"the simulated triangle turns {tri_rate:.2f}° per second, the real one "
        f"{rt.ae_mean_deg:.1f}° / {rt.time_mean_s:.0f} s = {real_tri_rate:.2f}°, so at the real "
        f"trial length it would turn about {tri_rate * rt.time_mean_s:.0f}°",
        f"inside the goal's {0.85:.2f}–{1:.1f} band for every shape",
    ]


def test_readme_table1_paragraph_numbers_come_from_the_trials(data):
    text = readme_paragraph()
    for fragment in readme_fragments(*data):
        assert flat(fragment) in text, fragment


def test_analysis_md_summary_numbers_come_from_the_trials(data):
    text = analysis_summary()
    trials, _ = data
    for fragment in analysis_fragments(*data):
        assert flat(fragment) in text, fragment
    rates = [rate(trials, "chen2015", shape) / 100 for shape in SHAPES]
    assert all(0.85 <= r <= 1.0 for r in rates)  # "inside the goal's 0.85–1.0 band"
