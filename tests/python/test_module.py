"""The Python module `tics` (python/) against the `tics` binary it wraps.

`tics.run` must give what `tics run --json` prints and the rows `tics sweep` writes, refuse
what the CLI refuses with the CLI's words, survive any keyword arguments, and stop on Ctrl-C;
`tics.sweep` shows one progress bar and returns what `tics.read` gives.
The module is installed by tests/run_all.sh (`pip install ./python`) before pytest runs.
"""

import _thread
import inspect
import json
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import tqdm.auto
import tqdm.std
from conftest import REPO, require_sweep, run as run_cli, tics_bin
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tics as pytics

# The configurations of the engine's scenario table (src/engine/scenarios.rs), at sizes
# that keep the test short: RU's update order on sorting and the maze, the Shaping
# Component's choice without exploration under both decision rules, and the transparency
# protocol's instruction rates and errors on the maze.
SCENARIOS = [
    dict(model="FB+RU", domain="sorting"),
    dict(model="RL+FB+RU", domain="sorting"),
    dict(model="RL+FB+RU", domain="maze", episodes=60),
    dict(model="FB+PU", domain="sorting", epsilon=0.0, decision="arbitrate"),
    dict(model="FB+PU", domain="sorting", epsilon=0.0, decision="im-only"),
    dict(model="FB+PU", domain="maze", episodes=40, max_steps=60, instruction_rate=0.5),
    dict(model="FB+PU", domain="maze", episodes=40, max_steps=60, instruction_error=0.25),
]
SIZE = dict(sessions=64, episodes=200, stable_episodes=10, seed=2026)

PARAMETERS = {p["keyword"]: p for p in pytics.PARAMETERS}


@pytest.fixture(scope="module")
def binary():
    path = tics_bin()
    require_sweep(path)
    return path


def flags(kwargs):
    """`kwargs` as `tics run` flags (`--name=value`, so that `-1` is a value)."""
    return [f"--{PARAMETERS[k]['name']}={v}" for k, v in kwargs.items()]


def cli_run(binary, kwargs, *extra):
    return subprocess.run(
        [str(binary), "run", *flags(kwargs), *extra], capture_output=True, text=True
    )


@pytest.mark.parametrize("scenario", SCENARIOS, ids=lambda s: " ".join(map(str, s.values())))
def test_run_equals_cli_json(binary, scenario):
    kwargs = {**SIZE, **scenario}
    done = cli_run(binary, kwargs, "--json", "--ci", "95")
    assert done.returncode == 0, done.stderr
    cli = json.loads(done.stdout)
    result = pytics.run(**kwargs, ci=95)
    summary = result.summary.to_pylist()
    assert [c["criterion"] for c in cli["criteria"]] == [r["criterion"] for r in summary]
    for c, r in zip(cli["criteria"], summary):
        for key in ("sessions", "not_converged", "p50", "p90", "p99", "max_feedback",
                    "max_instructions", "max_signals", "iqm"):
            value = c["intervals"][key] if key == "iqm" else c[key]
            assert r[key] == value, (key, c, r)
        for q in ("p50", "p90", "p99"):
            lo, hi = c["intervals"][q]["lo"], c["intervals"][q]["hi"]
            assert r[f"{q}_lo"] == lo
            assert r[f"{q}_hi"] == (float("inf") if hi is None and lo is not None else hi)
    assert result.session_steps == cli["session_steps"]
    assert result.diverged == cli["diverged"]
    assert result.sessions.num_rows == kwargs["sessions"] * len(summary)


def test_tables_equal_the_rows_tics_sweep_writes(binary, tmp_path):
    sweep = tmp_path / "one.toml"
    sweep.write_text(
        'name = "one"\nseed = 11\n[defaults]\nsessions = 40\nepisodes = 120\n'
        'stable-episodes = 10\n[[experiment]]\nname = "e"\ndomain = "maze"\n'
        'model = "RL+FB+PU"\ninstruction-error = 0.25\nfeedback-rate = 0.5\n'
    )
    out = tmp_path / "out"
    run_cli(binary, "sweep", sweep, "--out", out)
    result = pytics.run(domain="maze", model="RL+FB+PU", instruction_error=0.25,
                        feedback_rate=0.5, sessions=40, episodes=120, stable_episodes=10,
                        seed=11)
    for kind, table in (("sessions", result.sessions), ("curves", result.curves)):
        written = pq.read_table(out / kind / "experiment=e" / "config-0000.parquet")
        assert table.schema.remove_metadata() == written.schema.remove_metadata()
        assert table.equals(written.replace_schema_metadata(None)), kind
    # The same files through the module's sweep, report and read.
    again = tmp_path / "again"
    swept = pytics.sweep(sweep, again, progress=False)
    assert pytics.report(again) == run_cli(binary, "report", again)
    assert pytics.report(again, "csv", ci=90) == run_cli(binary, "report", again,
                                                         "--format", "csv", "--ci", "90")
    lazy = pytics.read(again)
    sessions = lazy.sessions.collect()
    assert sessions["experiment"].unique().to_list() == ["e"]
    assert sessions.drop("experiment").equals(result.to_polars().sessions)
    assert lazy.curves.collect().drop("experiment").equals(result.to_polars().curves)
    # What the sweep returns is what `read` gives.
    assert swept.sessions.collect().equals(sessions)
    assert swept.curves.collect().equals(lazy.curves.collect())


# Six configurations, each a fraction of a second.
SIX = (
    'name = "six"\nseed = 3\n[defaults]\nsessions = 16\nepisodes = 40\n'
    'stable-episodes = 5\n[[experiment]]\nname = "e"\ndomain = ["sorting", "maze"]\n'
    'model = ["FB", "FB+PU", "RL+FB+PU"]\n'
)


class CountingBar(tqdm.std.tqdm):
    """tqdm's text bar, remembering every bar opened."""

    opened = []

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        CountingBar.opened.append(self)


def test_a_sweep_shows_one_bar_of_its_configurations_not_a_line_each(tmp_path, monkeypatch,
                                                                     capfd):
    sweep = tmp_path / "six.toml"
    sweep.write_text(SIX)
    CountingBar.opened = []
    monkeypatch.setattr(tqdm.auto, "tqdm", CountingBar)
    results = pytics.sweep(sweep, tmp_path / "out")
    err = capfd.readouterr().err
    assert len(CountingBar.opened) == 1
    bar = CountingBar.opened[0]
    assert (bar.total, bar.n) == (6, 6)
    assert "6/6" in err
    # `tics sweep`'s lines but the one per configuration ("[1/6] e config-0000 …").
    assert "sweep `six` (seed 3): 6 configurations into" in err
    assert "ran 6 units in" in err
    assert not re.search(r"\[\d+/6\]", err), err
    assert results.sessions.select("config_index").unique().collect().height == 6
    assert results.curves.collect().height == 6 * 40
    # Resumed with nothing left to run: the lines say so, and no bar opens.
    again = pytics.sweep(sweep, tmp_path / "out")
    err = capfd.readouterr().err
    assert len(CountingBar.opened) == 1
    assert "6 of 6 configurations already done, 0 to run" in err
    assert again.sessions.collect().equals(results.sessions.collect())


def test_a_sweep_without_a_bar_still_says_what_it_did(tmp_path, monkeypatch, capfd):
    sweep = tmp_path / "six.toml"
    sweep.write_text(SIX)
    CountingBar.opened = []
    monkeypatch.setattr(tqdm.auto, "tqdm", CountingBar)
    pytics.sweep(sweep, tmp_path / "out", progress=False)
    err = capfd.readouterr().err
    assert CountingBar.opened == []
    assert "ran 6 units in" in err and "6/6" not in err


def test_the_cli_still_prints_a_line_per_configuration(binary, tmp_path):
    sweep = tmp_path / "six.toml"
    sweep.write_text(SIX)
    done = subprocess.run([str(binary), "sweep", str(sweep), "--out", str(tmp_path / "out"),
                           "--no-report"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert len(re.findall(r"^\[\d/6\] e config-000\d ", done.stderr, re.M)) == 6


@pytest.fixture
def ctrl_c_handled():
    """Python's own Ctrl-C handler on SIGINT for the test's length. A shell starts a background
    job with SIGINT ignored, Python then installs no handler, and `interrupt_main` (like a real
    Ctrl-C) does nothing: the test would run the whole simulation and fail, whatever the module
    does."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_ctrl_c_stops_a_sweep_and_says_what_is_kept(tmp_path, monkeypatch, capfd, ctrl_c_handled):
    # Three maze RL configurations of a million sessions: minutes each, interrupted after
    # half a second, before the first is complete (no timing is asserted: a Ctrl-C that did
    # not stop the sweep would make this test last those minutes).
    sweep = tmp_path / "long.toml"
    sweep.write_text('name = "long"\nseed = 1\n[defaults]\nsessions = 1000000\n'
                     '[[experiment]]\nname = "e"\ndomain = "maze"\nmodel = "RL"\n'
                     'gamma = [0.8, 0.9, 0.95]\n')
    CountingBar.opened = []
    monkeypatch.setattr(tqdm.auto, "tqdm", CountingBar)

    def press():
        time.sleep(0.5)
        _thread.interrupt_main()

    threading.Thread(target=press, daemon=True).start()
    with pytest.raises(KeyboardInterrupt):
        pytics.sweep(sweep, tmp_path / "out")
    err = capfd.readouterr().err
    assert "stopped: 0 of 3 configurations are complete in" in err, err
    [bar] = CountingBar.opened
    assert (bar.total, bar.n) == (3, 0)
    assert not list((tmp_path / "out").glob("sessions/*/*.parquet"))


def test_a_bad_sweep_raises_value_error_before_any_bar(tmp_path, monkeypatch):
    sweep = tmp_path / "bad.toml"
    sweep.write_text(SIX.replace('"FB+PU"', '"FB+XX"'))
    CountingBar.opened = []
    monkeypatch.setattr(tqdm.auto, "tqdm", CountingBar)
    with pytest.raises(ValueError, match="FB\\+XX"):
        pytics.sweep(sweep, tmp_path / "out")
    assert CountingBar.opened == []
    assert not (tmp_path / "out").exists()


def invalid_values():
    """A value `tics run` refuses for each parameter that has one, and combinations."""
    for p in pytics.PARAMETERS:
        keyword, kind = p["keyword"], p["kind"]
        if p["choices"]:
            yield {keyword: "nonsense"}
        elif kind == "float":
            yield {keyword: "x"}
            # Non-negative parameters accept 1.5; a probability or step size does not.
            yield {keyword: -1.0 if keyword in ("epsilon_decay", "ask_below") else 1.5}
        elif kind == "int":
            yield {keyword: -1}
            yield {keyword: 2.5}
            if keyword in ("sessions", "episodes", "max_steps", "stable_episodes"):
                yield {keyword: 0}
    yield {"episodes": 50, "stable_episodes": 60}
    yield {"episodes": 100000, "max_steps": 100000}
    yield {"domain": "sorting", "map": "some.map"}
    yield {"domain": "maze", "map": "/no/such/file.map"}


@pytest.mark.parametrize("kwargs", list(invalid_values()), ids=str)
def test_invalid_parameters_raise_value_error_with_the_cli_message(binary, kwargs):
    with pytest.raises(ValueError) as raised:
        pytics.run(**kwargs)
    done = cli_run(binary, kwargs)
    assert done.returncode == 2, done.stderr
    assert str(raised.value) in done.stderr


@pytest.mark.parametrize("options", [{"engine": "fast"}, {"threads": -1}, {"ci": 100},
                                     {"ci": "x"}])
def test_invalid_run_options_raise_value_error(options):
    with pytest.raises(ValueError):
        pytics.run(sessions=2, episodes=5, stable_episodes=1, **options)


def test_run_refuses_positional_and_unknown_arguments():
    with pytest.raises(TypeError):
        pytics.run("sorting")
    with pytest.raises(TypeError):
        pytics.run(sessionz=5)


def test_an_ignored_parameter_is_warned_about_not_refused():
    with pytest.warns(UserWarning, match="alpha has no effect on model FB"):
        result = pytics.run(model="FB", alpha=0.5, sessions=4, episodes=20, stable_episodes=5)
    assert result.sessions.num_rows == 4 * 2


JUNK = st.one_of(
    st.none(), st.booleans(), st.text(max_size=8), st.floats(allow_nan=True),
    st.integers(min_value=-(2**70), max_value=2**70), st.lists(st.integers(), max_size=2),
)
SMALL = st.one_of(st.integers(min_value=-1, max_value=12), JUNK)


@st.composite
def keyword_arguments(draw):
    kwargs = {k: draw(SMALL) for k in ("sessions", "episodes", "max_steps")}
    for keyword, p in PARAMETERS.items():
        if keyword in kwargs or not draw(st.booleans()):
            continue
        choices = st.sampled_from(p["choices"]) if p["choices"] else JUNK
        kwargs[keyword] = draw(st.one_of(choices, JUNK, st.just(p["default"])))
    return kwargs


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(keyword_arguments())
def test_no_keyword_arguments_crash_the_interpreter(kwargs):
    try:
        result = pytics.run(**kwargs, threads=1, progress=False)
    except ValueError:
        return
    assert result.summary.num_rows >= 1
    assert result.sessions.num_rows == result.summary["sessions"][0].as_py() * \
        result.summary.num_rows


def test_ctrl_c_stops_a_long_run_before_it_ends(ctrl_c_handled):
    # Maze RL without a teacher, 2 million sessions: some ten minutes of simulation on two
    # cores, interrupted after half a second. The progress reports say that the interruption
    # came while it ran; a Ctrl-C that did not stop the simulation would make this test last
    # the ten minutes (no timing is asserted).
    params = {"domain": "maze", "model": "RL", "sessions": 2000000, "episodes": 1000}
    reports = []

    def press():
        time.sleep(0.5)
        _thread.interrupt_main()

    threading.Thread(target=press, daemon=True).start()
    with pytest.raises(KeyboardInterrupt):
        pytics._tics.run(params, "batch", 0, None, lambda *report: reports.append(report))
    assert reports, "the run reported no progress before it was stopped"
    done, total = reports[-1]
    assert done * 2 < total, f"stopped at {done} of {total} session-steps"
    # The module is usable after an interruption.
    assert pytics.run(sessions=4, episodes=20, stable_episodes=5).sessions.num_rows == 8


def test_progress_reaches_a_callback_with_the_gil():
    seen = []
    bar = pytics._Bar(False)
    bar.tqdm = lambda **kw: Recorder(seen, **kw)
    bar.started -= 10  # As if the run had lasted longer than a second already.
    pytics._tics.run({"sessions": 2000, "episodes": 300, "domain": "maze"}, "batch", 0, None, bar)
    bar.close()
    assert seen and seen[-1] > 0


class Recorder:
    """A stand-in for tqdm that records the positions it is moved to."""

    def __init__(self, seen, total, **_):
        self.seen, self.n, self.total = seen, 0, total

    def update(self, by):
        self.n += by
        self.seen.append(self.n)

    def close(self):
        pass


def test_the_stubs_list_the_table():
    stub = (REPO / "python" / "tics" / "__init__.pyi").read_text()
    namespace = {}
    exec(compile(stub, "__init__.pyi", "exec"), namespace)
    stubbed = inspect.signature(namespace["run"]).parameters
    runtime = inspect.signature(pytics.run).parameters
    assert list(stubbed) == list(runtime)
    for name, parameter in runtime.items():
        assert stubbed[name].default == parameter.default, name
        assert stubbed[name].kind == inspect.Parameter.KEYWORD_ONLY
    assert all(p["keyword"] in pytics.run.__doc__ for p in pytics.PARAMETERS)
