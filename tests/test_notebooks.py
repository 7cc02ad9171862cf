"""The notebook series: paired files in step, outputs stripped, and every notebook runs.

Each notebook is executed top to bottom with ``T2MLAB_SMOKE=1`` (the same code with smaller
numbers), one test per notebook; any error fails the test. All notebooks share one cache
folder so the small embedded corpus is generated once per test session.
"""

import os
import time
from pathlib import Path

import jupytext
import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
PAIRS = sorted(NOTEBOOKS.glob("[0-9][0-9]_*.py"))


def _sources(nb) -> list[tuple[str, str]]:
    return [(cell.cell_type, cell.source.strip()) for cell in nb.cells]


def test_the_series_exists_and_is_numbered_without_gaps():
    numbers = [int(p.name[:2]) for p in PAIRS]
    assert numbers == list(range(len(numbers))) and len(numbers) >= 1, f"notebooks must be numbered 00, 01, ...: {numbers}"


@pytest.mark.parametrize("script", PAIRS, ids=lambda p: p.stem)
def test_notebook_pair_is_in_step_and_has_no_outputs(script):
    ipynb = script.with_suffix(".ipynb")
    assert ipynb.is_file(), f"{ipynb.name} is missing; run `make sync-notebooks`"
    stored = nbformat.read(ipynb, as_version=4)
    assert _sources(stored) == _sources(jupytext.read(script)), f"{ipynb.name} and {script.name} differ; run `make sync-notebooks`"
    for cell in stored.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, f"{ipynb.name} was committed with outputs"


@pytest.mark.parametrize("script", PAIRS, ids=lambda p: p.stem)
def test_notebook_has_title_summary_and_exercises(script):
    nb = jupytext.read(script)
    markdown = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    assert nb.cells[0].cell_type == "markdown" and nb.cells[0].source.startswith("# "), "the first cell is an H1 title"
    assert "## Summary" in markdown and "## Exercises" in markdown
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    assert "T2MLAB_SMOKE" in code, "the parameters cell must read the smoke switch"
    assert "import *" not in code


@pytest.fixture(scope="session")
def notebook_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("t2mlab-cache")


@pytest.mark.parametrize("script", PAIRS, ids=lambda p: p.stem)
def test_notebook_runs_top_to_bottom_in_smoke_mode(script, notebook_cache, monkeypatch):
    monkeypatch.setenv("T2MLAB_SMOKE", "1")
    monkeypatch.setenv("T2MLAB_CACHE", str(notebook_cache))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("PYVISTA_OFF_SCREEN", "true")
    monkeypatch.setenv("OMP_NUM_THREADS", os.environ.get("OMP_NUM_THREADS", "1"))  # smoke sizes: one thread is fastest
    nb = nbformat.read(script.with_suffix(".ipynb"), as_version=4)
    client = NotebookClient(nb, timeout=240, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOKS)}})
    start = time.perf_counter()
    client.execute()
    seconds = time.perf_counter() - start
    print(f"{script.stem}: {seconds:.1f} s")  # measured, not asserted (the machine's speed varies)
    figures = sum(1 for c in nb.cells if c.cell_type == "code" for o in c.outputs if "image/png" in o.get("data", {}))
    assert figures >= 1, "every notebook leaves the reader with at least one picture"
