"""plots.py writes one readable, non-blank PNG per figure, on both datasets; the profiles'
data and the forest plot's reading of `tics compare` are checked without pixels."""

import subprocess
import sys

import matplotlib.colors
import matplotlib.image
import numpy as np
import polars as pl
import pytest

import plots
import tables
from conftest import ANALYSIS, REPO, run


def expected_names(dataset):
    curves = tables.scan_curves(dataset.path).select("experiment", "domain").unique().collect()
    cdfs = (tables.scan_sessions(dataset.path).select("experiment", "domain", "criterion")
            .unique().collect())
    return sorted(
        [f"curves-{e}-{d}.png" for e, d in curves.iter_rows()]
        + [f"{kind}-{e}-{d}-{c}.png" for e, d, c in cdfs.iter_rows()
           for kind in ("cdf", "profile")]
    )


def assert_readable(path):
    image = matplotlib.image.imread(path)
    height, width = image.shape[:2]
    assert height >= 300 and width >= 400, path
    ink = (image[..., :3] < 0.9).any(axis=-1).mean()  # share of pixels that are not white
    assert 0.01 < ink < 0.9, (path, ink)
    assert image[..., :3].std() > 0.05, path


def test_figures(dataset, tmp_path):
    paths = plots.learning_curves(tables.scan_curves(dataset.path).collect(), tmp_path)
    sessions = tables.scan_sessions(dataset.path).collect()
    paths += plots.convergence_cdfs(sessions, tmp_path)
    paths += plots.performance_profiles(sessions, tmp_path, resamples=200)
    assert sorted(p.name for p in paths) == expected_names(dataset)
    for path in paths:
        assert_readable(path)


def test_log_axis_only_when_wide():
    assert plots._wide(4, 400)
    assert not plots._wide(4, 30)
    assert not plots._wide(0, 30)


def test_one_colour_per_model(synthetic_dataset):
    sessions = tables.scan_sessions(synthetic_dataset.path).collect()
    colours = plots.model_colours(sessions)
    assert set(colours) == set(sessions["model"].unique())
    assert len(set(colours.values())) == len(colours)


def test_cli_writes_pngs(synthetic_dataset, tmp_path):
    out = tmp_path / "figures"
    printed = run(sys.executable, ANALYSIS / "plots.py", synthetic_dataset.path,
                  "--out", out, "--window", "5").split()
    assert sorted(p.rsplit("/", 1)[-1] for p in printed) == expected_names(synthetic_dataset)
    assert sorted(p.name for p in out.iterdir()) == expected_names(synthetic_dataset)


def test_smoothing_is_a_trailing_moving_average():
    curve = pl.DataFrame({"episode": [3, 2, 1, 0], "steps_median": [40.0, 30.0, 20.0, 10.0],
                          "steps_min": [4.0, 3.0, 2.0, 1.0], "steps_max": [8.0, 6.0, 4.0, 2.0]})
    smoothed = plots.smooth(curve, 2)
    assert smoothed["episode"].to_list() == [0, 1, 2, 3]
    assert smoothed["steps_median"].to_list() == [10.0, 15.0, 25.0, 35.0]
    assert smoothed["steps_max"].to_list() == [2.0, 3.0, 5.0, 7.0]


# --- performance profiles ---------------------------------------------------------------

def profile_of(sessions, experiment, criterion, **kwargs):
    return (plots.profiles(sessions, **kwargs)
            .filter((pl.col("experiment") == experiment) & (pl.col("criterion") == criterion)))


@pytest.fixture(scope="module")
def synthetic_sessions(synthetic_dataset):
    return tables.scan_sessions(synthetic_dataset.path).collect()


def test_profile_of_a_configuration_that_always_converges(synthetic_sessions):
    # ideal/sort4 converged in [10, 2, 3, 4, 1] steps: every resample ends at 1 as well.
    profile = profile_of(synthetic_sessions, "ideal", "sort4")
    assert profile["steps"].to_list() == [1, 2, 3, 4, 10]
    assert profile["fraction"].to_list() == pytest.approx([0.2, 0.4, 0.6, 0.8, 1.0])
    assert (profile["sessions"] == 5).all() and (profile["converged"] == 5).all()
    assert profile["lo"][-1] == profile["hi"][-1] == 1.0


def test_profile_counts_unconverged_sessions_and_never_reaches_one(synthetic_sessions):
    # ideal/sort5: [5, None, 7, None, 9]; the curve ends at 3 of 5 sessions.
    profile = profile_of(synthetic_sessions, "ideal", "sort5")
    assert profile["steps"].to_list() == [5, 7, 9]
    assert profile["fraction"].to_list() == pytest.approx([0.2, 0.4, 0.6])
    assert (profile["lo"] <= profile["fraction"]).all()
    assert (profile["fraction"] <= profile["hi"]).all()
    # At the last x a resample's fraction is Binomial(5, 0.6) / 5, whose 2.5 % and 97.5 %
    # quantiles are 1/5 (P(0) = 0.01, P(<= 1) = 0.09) and 5/5 (P(5) = 0.08).
    assert (profile["lo"][-1], profile["hi"][-1]) == (0.2, 1.0)
    for column in ("fraction", "lo", "hi"):
        assert (profile[column].diff().drop_nulls() >= 0).all(), column


def test_profile_of_a_configuration_where_nothing_converged(synthetic_sessions):
    profile = plots.profiles(synthetic_sessions).filter(
        (pl.col("experiment") == "sparse") & (pl.col("config_index") == 2))
    assert profile.height == 2  # one row per criterion
    assert profile["steps"].null_count() == 2
    assert profile.select("fraction", "lo", "hi").sum().row(0) == (0.0, 0.0, 0.0)


def many_sessions(sessions, steps):
    """ideal/sort4's configuration with one session per entry of `steps` (None: did not
    converge)."""
    first = sessions.filter((pl.col("experiment") == "ideal") & (pl.col("criterion") == "sort4"))
    return pl.concat([first.head(1)] * len(steps)).with_columns(
        pl.Series("session", range(len(steps)), dtype=pl.UInt32),
        pl.Series("steps_to_convergence", steps, dtype=pl.UInt64),
        pl.Series("converged", [x is not None for x in steps]),
    )


def test_profile_band_is_deterministic_and_per_configuration(synthetic_sessions):
    everything = plots.profiles(synthetic_sessions)
    alone = plots.profiles(synthetic_sessions.filter(pl.col("experiment") == "ideal"))
    assert alone.equals(everything.filter(pl.col("experiment") == "ideal"))
    assert plots.profiles(synthetic_sessions).equals(everything)
    # With 5 sessions the percentiles are too coarse to move with the seed; with 200 they do.
    many = many_sessions(synthetic_sessions, [None if i % 4 == 0 else i for i in range(200)])
    band = plots.profiles(many)
    other_seed = plots.profiles(many, seed=1)
    assert other_seed["fraction"].equals(band["fraction"])
    assert not other_seed["lo"].equals(band["lo"])
    assert band["fraction"][-1] == 0.75


def test_profile_band_matches_a_direct_bootstrap():
    """The band drawn through multinomial counts is the bootstrap over resampled sessions:
    compare it with resampling the 400 sessions themselves, and with the normal approximation
    of a proportion's interval, at several x."""
    n, resamples, level = 400, 2000, 95
    rng = np.random.default_rng(5)
    steps = rng.integers(0, 3000, n).astype(float)
    steps[rng.random(n) < 0.25] = np.inf  # about a quarter never converge
    converged = steps[np.isfinite(steps)]
    x, fraction, lo, hi = plots.profile_band(converged, n, np.random.default_rng(0), level,
                                             resamples)
    direct = np.array([
        np.searchsorted(np.sort(rng.choice(steps, n)), x, side="right") / n
        for _ in range(resamples)
    ])
    direct_lo, direct_hi = np.percentile(direct, [2.5, 97.5], axis=0)
    assert fraction[-1] == pytest.approx(len(converged) / n)
    for i in np.linspace(0, len(x) - 1, 9).astype(int):
        assert lo[i] == pytest.approx(direct_lo[i], abs=0.015), i
        assert hi[i] == pytest.approx(direct_hi[i], abs=0.015), i
        half = 1.96 * np.sqrt(fraction[i] * (1 - fraction[i]) / n)
        assert hi[i] - lo[i] == pytest.approx(2 * half, rel=0.25, abs=0.01), i


def test_profile_refuses_a_level_outside_0_100(synthetic_sessions):
    with pytest.raises(ValueError, match="within"):
        plots.profiles(synthetic_sessions, level=100)


def test_profile_figure_has_a_log_axis_and_a_curve_per_configuration(synthetic_sessions):
    data = plots.profiles(synthetic_sessions).filter(pl.col("experiment") == "sparse")
    frame = data.filter(pl.col("criterion") == "sort5")
    fig = plots.draw_profiles(frame, ["instruction_rate"],
                              plots.model_colours(synthetic_sessions), "t")
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 3  # one panel per instruction rate
    for ax, converged in zip(axes, [1.0, 2 / 3, 0.0]):
        assert ax.get_xscale() == "symlog"
        (line,) = ax.get_lines()
        assert line.get_ydata()[-1] == pytest.approx(converged)
    assert "none converged" in axes[2].get_legend().get_texts()[0].get_text()


# --- forest plot of `tics compare` --------------------------------------------------------

COMPARE_CSV = """\
experiment,criterion,model,instruction_rate,statistic,a,a_lo,a_hi,b,b_lo,b_hi,ratio,ratio_lo,ratio_hi,differs
sparse,sort4,FB+PU,1,p99,94,91,94,120,110,130,1.28,1.2,1.4,true
sparse,sort4,FB+PU,1,p50,60,55,65,62,58,66,1.03,0.95,1.12,false
sparse,sort4,FB+PU,0.5,p50,80,70,90,60,50,70,0.75,0.6,0.9,true
sparse,sort4,FB+PU,0.5,p99,150,140,inf,140,130,inf,0.93,0.5,inf,false
sparse,horizon,RL,,p50,,,,,,,,,,false
sparse,horizon,RL,,p99,100,90,110,,,,,,,false
ideal,sort5,FB,,iqm,349,337,362,349,337,362,1,0.96,1.04,false
"""
CELLS = ["sort4, FB+PU, instruction_rate = 1", "sort4, FB+PU, instruction_rate = 0.5",
         "horizon, RL"]


@pytest.fixture
def compare_csv(tmp_path):
    path = tmp_path / "compare.csv"
    path.write_text(COMPARE_CSV)
    return path


def test_forest_rows_read_the_compare_contract(compare_csv):
    rows = plots.forest_rows(plots.read_compare(compare_csv))
    sparse = rows.filter(pl.col("experiment") == "sparse")
    assert list(dict.fromkeys(sparse["cell"])) == CELLS
    assert sparse["differs"].to_list() == [True, False, True, False, False, False]
    assert sparse["ratio_hi"][3] == float("inf")
    assert sparse["ratio"].null_count() == 2  # NA: nothing to divide


def test_forest_figure(compare_csv):
    rows = plots.forest_rows(plots.read_compare(compare_csv))
    fig = plots.draw_forest(rows.filter(pl.col("experiment") == "sparse"), "t")
    p50, p99 = fig.axes
    assert [p50.get_title(), p99.get_title()] == ["p50", "p99"]  # statistics in order
    assert [t.get_text() for t in p50.get_yticklabels()] == list(reversed(CELLS))
    red = matplotlib.colors.to_rgba(plots.DIFFERS_COLOUR)
    for ax, differing in ((p50, 1), (p99, 1)):
        assert ax.get_xscale() == "log"
        assert any(list(line.get_xdata()) == [1.0, 1.0] for line in ax.get_lines())
        points = [line for line in ax.get_lines() if line.get_marker() == "o"
                  and len(line.get_xdata()) == 1]
        filled = [line for line in points
                  if matplotlib.colors.to_rgba(line.get_markerfacecolor()) == red]
        assert len(filled) == differing
        assert "NA" in [t.get_text() for t in ax.texts]
    # The open upper end of p99 at rate 0.5 is drawn up to the axis' edge, with an arrow.
    arrows = [line for line in p99.get_lines() if line.get_marker() == ">"]
    assert [a.get_xdata()[0] for a in arrows] == [p99.get_xlim()[1]]


def test_forest_plots_write_one_png_per_experiment(compare_csv, tmp_path):
    paths = plots.forest_plots(plots.read_compare(compare_csv), tmp_path)
    assert [p.name for p in paths] == ["forest-sparse.png", "forest-ideal.png"]
    for path in paths:
        image = matplotlib.image.imread(path)
        assert image[..., :3].std() > 0.05, path


def test_forest_rows_read_what_tics_compare_writes(tics, quick_results, tmp_path):
    """The real CSV: two seeds of the quick sweep's ideal experiment, through the binary."""
    sweep = REPO / "sweeps" / "quick.toml"
    text = sweep.read_text().replace("seed = 1", "seed = 2", 1)
    other_sweep = tmp_path / "quick2.toml"
    other_sweep.write_text(text)
    other = tmp_path / "quick2"
    subprocess.run([tics, "sweep", other_sweep, "--out", other], check=True,
                   capture_output=True)
    out = subprocess.run([tics, "compare", quick_results, other, "--format", "csv",
                          "--statistics", "p50,p99"], check=True, capture_output=True, text=True)
    path = tmp_path / "compare.csv"
    path.write_text(out.stdout)
    compare = plots.read_compare(path)
    rows = plots.forest_rows(compare)
    assert rows.height == compare.height > 0
    # Labels hold the swept parameter as `name = value` and none of the undrawn columns.
    sparse = rows.filter(pl.col("experiment") == "sparse-instructions")
    assert sparse["cell"].str.contains("instruction_rate = 0.5").any()
    assert not rows["cell"].str.contains("sessions_a|diff_lo|experiment_b").any()
    assert set(rows["statistic"]) == {"p50", "p99"}
    (tmp_path / "forest").mkdir()
    paths = plots.forest_plots(compare, tmp_path / "forest")
    assert len(paths) == compare["experiment"].n_unique()


def test_forest_refuses_what_is_not_a_compare_csv(tmp_path):
    path = tmp_path / "report.csv"
    path.write_text("experiment,criterion,model,steps\nx,sort4,FB,3\n")
    with pytest.raises(ValueError, match="no column statistic, a, a_lo"):
        plots.forest_rows(plots.read_compare(path))
    path.write_text(COMPARE_CSV.replace(",true\n", ",yes\n", 1))
    with pytest.raises(ValueError, match="`differs` must be `true` or `false`, got 'yes' in row 2"):
        plots.forest_rows(plots.read_compare(path))


def test_cli_draws_forest_plots_without_a_dataset(compare_csv, tmp_path):
    printed = run(sys.executable, ANALYSIS / "plots.py", "--compare", compare_csv,
                  "--out", tmp_path / "figures").split()
    assert [p.rsplit("/", 1)[-1] for p in printed] == ["forest-sparse.png", "forest-ideal.png"]
    bad = tmp_path / "bad.csv"
    bad.write_text("experiment\nx\n")
    result = subprocess.run([sys.executable, ANALYSIS / "plots.py", "--compare", bad,
                             "--out", tmp_path], capture_output=True, text=True)
    assert result.returncode == 2
    assert "tics compare A B --format csv" in result.stderr


def test_a_panel_above_an_empty_slot_labels_its_shared_x_axis():
    """Seven panels in rows of four: with a shared x axis, the bottom row and the fourth panel
    of the top row (nothing below it) label their ticks; the other three of the top row do not."""
    fig, axes = plots._figure(7, "seven", sharex=True)
    labelled = [ax.xaxis.get_tick_params(which="major")["labelbottom"] for ax in axes[:7]]
    assert labelled == [False, False, False, True, True, True, True]
    plots.plt.close(fig)
