"""analysis/tour.ipynb, executed as Jupyter would (nbclient, on an ipykernel of this
environment): every cell runs without error, the sweep shows one progress bar — a widget,
as in JupyterLab — whose count reaches its configurations, and the cells show what they say:
the task file, the tables, the learning curves and `explain.py`'s three pictures. The
committed file keeps no outputs."""


import nbformat
import pytest
from conftest import ANALYSIS
from ipykernel.kernelspec import write_kernel_spec
from nbclient import NotebookClient

NOTEBOOK = ANALYSIS / "tour.ipynb"
WIDGET = "application/vnd.jupyter.widget-view+json"
MODELS = ["FB", "FB+PU", "RL+FB", "RL+FB+PU"]


def cell(nb, text):
    """The one code cell whose source holds `text`."""
    cells = [c for c in nb.cells if c.cell_type == "code" and text in c.source]
    assert len(cells) == 1, f"{len(cells)} cells hold {text!r}"
    return cells[0]


def text_of(outputs, name="stdout"):
    return "".join(o.get("text", "") for o in outputs
                   if o.output_type == "stream" and o.name == name)


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    # The kernel is this interpreter's, whatever `python3` kernels the user has installed:
    # JUPYTER_PATH is searched before their own folders.
    jupyter = tmp_path_factory.mktemp("jupyter")
    write_kernel_spec(jupyter / "kernels" / "python3")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("JUPYTER_PATH", str(jupyter))
        nb = nbformat.read(NOTEBOOK, as_version=4)
        client = NotebookClient(nb, timeout=300, kernel_name="python3", store_widget_state=True,
                                resources={"metadata": {"path": str(ANALYSIS)}})
        # A cell that raises makes `execute` raise CellExecutionError, naming the cell.
        client.execute()
    return nb


def test_the_committed_notebook_has_no_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    for c in nb.cells:
        if c.cell_type == "code":
            assert c.outputs == [] and c.execution_count is None, c.source[:60]


def test_every_cell_runs(executed):
    for c in executed.cells:
        if c.cell_type == "code":
            errors = [o for o in c.outputs if o.output_type == "error"]
            assert not errors, (c.source[:60], errors)


def test_the_task_file_is_written(executed):
    printed = text_of(cell(executed, "tics.gymnasium.convert").outputs)
    assert printed.splitlines()[2] == 'name = "FrozenLake-v1"'


def test_the_sweep_shows_one_bar_that_reaches_its_configurations(executed):
    outputs = cell(executed, "tics.sweep(").outputs
    bars = [o for o in outputs if o.output_type == "display_data" and WIDGET in o.data]
    assert len(bars) == 1, outputs
    # The lines `tics sweep` prints beside the bar, not one per configuration.
    said = text_of(outputs, "stderr")
    assert "sweep `lake` (seed 1): 4 configurations into" in said
    assert "[1/4]" not in said
    # The bar's widgets as the kernel left them: the progress (its count, out of the
    # configurations) and the text beside it.
    state = executed.metadata.widgets["application/vnd.jupyter.widget-state+json"]["state"]
    progress = [w["state"] for w in state.values() if w["model_name"] == "FloatProgressModel"]
    assert [(p["value"], p["max"]) for p in progress] == [(4, 4)]
    labels = [w["state"]["value"] for w in state.values() if w["model_name"] == "HTMLModel"]
    assert any("4/4" in label for label in labels), labels


def test_the_sweep_is_read_into_pandas(executed):
    table = cell(executed, "groupby").outputs
    shown = "".join(o.data.get("text/plain", "") for o in table if o.output_type == "execute_result")
    for model in MODELS:
        assert model in shown
    report = text_of(cell(executed, "tics.report(").outputs)
    assert all(model in report for model in MODELS), report


def images(c):
    return [o for o in c.outputs if o.output_type == "display_data" and "image/png" in o.data]


@pytest.mark.parametrize("drawn", ["plots.learning_curves", "explain.policy_figure",
                                   "explain.meaning_figure", "explain.arbitration_figure"])
def test_each_picture_is_drawn_once(executed, drawn):
    assert len(images(cell(executed, drawn))) == 1


def test_the_arbitration_share_is_a_share_per_episode(executed):
    shown = cell(executed, "explain.arbitration_figure").outputs
    [table] = [o.data["text/plain"] for o in shown if o.output_type == "execute_result"]
    assert "shape: (5, 2)" in table and "im_share" in table
