"""plots.py writes one readable, non-blank PNG per figure, on both datasets."""

import sys

import matplotlib.image
import polars as pl

import plots
import tables
from conftest import ANALYSIS, run


def expected_names(dataset):
    curves = tables.scan_curves(dataset.path).select("experiment", "domain").unique().collect()
    cdfs = (tables.scan_sessions(dataset.path).select("experiment", "domain", "criterion")
            .unique().collect())
    return sorted(
        [f"curves-{e}-{d}.png" for e, d in curves.iter_rows()]
        + [f"cdf-{e}-{d}-{c}.png" for e, d, c in cdfs.iter_rows()]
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
    paths += plots.convergence_cdfs(tables.scan_sessions(dataset.path).collect(), tmp_path)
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
