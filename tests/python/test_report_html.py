"""report.py renders the quick sweep into one page that headless Chromium shows: its
screenshot is not blank, and the DOM holds the tables (with the binary's own figures) and
the inline images; a sweep with snapshots gains the pictures of what the learners learned.

Chromium comes from the system packages (`apt-get install chromium`; tests/run_all.sh installs
it).
Without it these tests fail rather than skip, so a page nobody looked at never passes.
"""

import base64
import csv
import io
import os
import shutil
import subprocess
import sys
from html.parser import HTMLParser

import matplotlib.image
import numpy as np
import pytest

import explain
import tables
from conftest import ANALYSIS, run
from test_explain import snapshot_results  # noqa: F401  (a fixture)

REPORT = ANALYSIS / "report.py"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
WINDOW = (1400, 2400)


def chromium():
    path = shutil.which("chromium")
    if path is None:
        pytest.fail("chromium is not on PATH: install it with `apt-get install chromium` "
                    "(tests/run_all.sh does); the HTML report is tested in a headless browser")
    return path


def browse(page, tmp_path, *flags):
    """Run headless Chromium on `page` with `flags`; return its stdout."""
    command = [chromium(), "--headless", "--disable-gpu", "--hide-scrollbars",
               f"--user-data-dir={tmp_path / 'chromium-profile'}",
               f"--window-size={WINDOW[0]},{WINDOW[1]}", *flags, page.as_uri()]
    if os.geteuid() == 0:
        command.insert(1, "--no-sandbox")  # Chromium refuses to run as root with its sandbox
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    if result.returncode != 0:
        pytest.fail(f"chromium exited {result.returncode}:\n{result.stderr[-3000:]}")
    return result.stdout


class Dom(HTMLParser):
    """The parts of a page the tests look at: tables as lists of rows of cell texts, the
    images' `src`, the header's text, and any reference to another resource."""

    def __init__(self, text):
        super().__init__()
        self.tables, self.images, self.external, self.header = [], [], [], []
        self.alts = []
        self._cell, self._in_header, self._in_body = None, False, False
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table":
            self.tables.append({"head": [], "body": []})
        elif tag == "tr":
            part = "body" if self._in_body else "head"
            self.tables[-1][part].append([])
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "img":
            self.images.append(attrs.get("src") or "")
            self.alts.append(attrs.get("alt") or "")
        elif tag == "header":
            self._in_header = True
        elif tag == "tbody":
            self._in_body = True
        elif tag == "thead":
            self._in_body = False
        for name in ("src", "href"):
            value = attrs.get(name) or ""
            if value and not value.startswith(("data:", "#")):
                self.external.append(value)

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            part = "body" if self._in_body else "head"
            self.tables[-1][part][-1].append("".join(self._cell).strip())
            self._cell = None
        elif tag == "header":
            self._in_header = False

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        if self._in_header:
            self.header.append(data)


@pytest.fixture(scope="module")
def page(tics, quick_results, tmp_path_factory):
    out = tmp_path_factory.mktemp("html") / "quick.html"
    printed = run(sys.executable, REPORT, quick_results, "--html", out, "--tics", tics)
    assert printed.strip() == str(out)
    return out


@pytest.fixture(scope="module")
def report_csv(tics, quick_results):
    text = run(tics, "report", quick_results, "--ci", "95", "--format", "csv")
    return list(csv.DictReader(io.StringIO(text)))


@pytest.fixture(scope="module")
def dom(page, tmp_path_factory):
    return Dom(browse(page, tmp_path_factory.mktemp("dom"), "--dump-dom"))


def test_screenshot_is_not_blank(page, tmp_path):
    shot = tmp_path / "page.png"
    browse(page, tmp_path, f"--screenshot={shot}")
    assert shot.is_file() and shot.stat().st_size > 10_000
    image = matplotlib.image.imread(shot)
    assert image.shape[:2] == (WINDOW[1], WINDOW[0])
    colours = np.unique(image[..., :3].reshape(-1, 3), axis=0)
    # Text on white alone gives a few dozen greys (anti-aliasing); the tables' shading and
    # the figures' colours give hundreds.
    assert len(colours) > 200, len(colours)
    ink = (image[..., :3] < 0.9).any(axis=-1).mean()
    assert 0.02 < ink < 0.9, ink


def test_three_tables_per_experiment_with_rows(dom, report_csv):
    experiments = list(dict.fromkeys(r["experiment"] for r in report_csv))
    assert len(dom.tables) == 3 * len(experiments)
    for table in dom.tables:
        assert len(table["head"]) == 1 and table["head"][0][:2] == ["domain", "criterion"]
        assert len(table["body"]) > 0
        assert all(len(row) == len(table["head"][0]) for row in table["body"])
    # The interaction-load tables have one row per line of `tics report --format csv`.
    loads = dom.tables[2::3]
    assert sum(len(t["body"]) for t in loads) == len(report_csv)


def expected_cell(row):
    """What the page must show for a CSV row: `p [lo, hi]` and `(n)` not converged."""
    if not row["steps"]:
        return "NA"
    bounds = ["∞" if b == "inf" else tables.format_human(float(b))
              for b in (row["lo"], row["hi"])]
    cell = f"{tables.format_human(float(row['steps']))} [{bounds[0]}, {bounds[1]}]"
    return cell + (f" ({row['not_converged']})" if row["not_converged"] != "0" else "")


def test_every_percentile_of_tics_report_is_on_the_page(dom, report_csv):
    cells = {c for table in dom.tables[0::3] for row in table["body"] for c in row}
    missing = [expected_cell(r) for r in report_csv if expected_cell(r) not in cells]
    assert not missing, missing[:5]
    assert any("[" in c and "]" in c for c in cells)  # the intervals are there


def test_images_are_inline_pngs_one_per_figure(dom, quick_results):
    curves = tables.scan_curves(quick_results).select("experiment", "domain").unique().collect()
    criteria = (tables.scan_sessions(quick_results).select("experiment", "domain", "criterion")
                .unique().collect())
    assert len(dom.images) == curves.height + criteria.height
    for src in dom.images:
        prefix = "data:image/png;base64,"
        assert src.startswith(prefix)
        data = base64.b64decode(src[len(prefix):], validate=True)
        assert data.startswith(PNG_SIGNATURE) and len(data) > 5_000
    assert dom.external == []  # no network, no other file


def test_header_names_directory_sweep_and_version(dom, tics, quick_results):
    header = " ".join(dom.header)
    assert str(quick_results.resolve()) in header
    assert "quick (seed 1" in header
    assert run(tics, "--version").strip() in header


@pytest.mark.parametrize("kind", ["missing", "empty", "file", "no-curves"])
def test_not_a_results_directory_exits_2(kind, tics, quick_results, tmp_path):
    target = tmp_path / "results"
    if kind == "empty":
        target.mkdir()
    elif kind == "file":
        target.write_text("not a directory\n")
    elif kind == "no-curves":
        shutil.copytree(quick_results / "sessions", target / "sessions")
    out = tmp_path / "page.html"
    result = subprocess.run([sys.executable, REPORT, target, "--html", out, "--tics", tics],
                            capture_output=True, text=True)
    assert result.returncode == 2, result.stderr
    assert "tics sweep FILE --out" in result.stderr
    assert ("no curves dataset" if kind == "no-curves" else "not a") in result.stderr
    assert not out.exists()


def test_missing_binary_and_refused_level_exit_2(quick_results, tmp_path, tics):
    out = tmp_path / "page.html"
    result = subprocess.run([sys.executable, REPORT, quick_results, "--html", out,
                             "--tics", tmp_path / "no-tics"], capture_output=True, text=True)
    assert result.returncode == 2
    assert "no tics binary at" in result.stderr and "--tics PATH" in result.stderr
    result = subprocess.run([sys.executable, REPORT, quick_results, "--html", out,
                             "--tics", tics, "--ci", "100"], capture_output=True, text=True)
    assert result.returncode == 2  # tics refuses the level; its message is passed on
    assert "--ci" in result.stderr and "100" in result.stderr
    assert not out.exists()


@pytest.fixture(scope="module")
def snapshot_dom(tics, snapshot_results, tmp_path_factory):
    out = tmp_path_factory.mktemp("html-snapshots") / "explained.html"
    run(sys.executable, REPORT, snapshot_results, "--html", out, "--tics", tics)
    return Dom(browse(out, tmp_path_factory.mktemp("dom-snapshots"), "--dump-dom"))


def test_the_pictures_of_what_the_learners_learned_are_on_the_page(snapshot_dom,
                                                                   snapshot_results):
    snaps = explain.load(snapshot_results)
    want = [caption for key in snaps.keys()
            for _, caption, _ in explain.pictures(snaps, key, 0)]
    assert len(want) == 9
    shown = [alt for alt in snapshot_dom.alts if alt in want]
    assert sorted(shown) == sorted(want)
    for kind in ("greedy action per cell", "meaning matrix", "the Instruction Model decided"):
        assert any(kind in alt for alt in shown), kind
    for src, alt in zip(snapshot_dom.images, snapshot_dom.alts):
        if alt in want:
            data = base64.b64decode(src.removeprefix("data:image/png;base64,"), validate=True)
            assert data.startswith(PNG_SIGNATURE) and len(data) > 5_000
    assert snapshot_dom.external == []


def test_a_sweep_without_snapshots_has_no_such_pictures(dom):
    assert not any("meaning matrix" in alt or "greedy action per cell" in alt
                   for alt in dom.alts)
