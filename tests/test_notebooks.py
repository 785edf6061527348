"""The executed notebooks in notebooks/ still run on a real Jupyter kernel, and what they
show is what they print now.

Every notebook is re-executed with nbclient on the ``python3`` kernel of ipykernel (the
test extra installs both; ipykernel's kernel spec lives in the environment's
share/jupyter, where jupyter_client looks). Every code cell must run without an error,
and its printed output must equal the stored one line by line, except lines that report
wall-clock time (:func:`is_timing`). The notebooks must run from the repository root as
well as from notebooks/: each is executed in a copy of that layout in a temporary folder
(so the figures it saves land there, not in the checkout).
"""

from __future__ import annotations

import importlib.util
import re
import shutil
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
NAMES = sorted(path.name for path in NOTEBOOKS.glob("*.ipynb"))
#: A figure a notebook saves and says so ("saved figures/<name>.png").
SAVED = re.compile(r"^saved (figures/\S+\.png)$")
#: The largest figure file we accept [bytes].
MAX_FIGURE = 250_000


def is_timing(line: str) -> bool:
    """A line that reports wall-clock time: a solve time in ms ("12.3 ms"), or a "wall clock" line."""
    return " ms" in line or "wall clock" in line


def stdout(cell) -> str:
    return "".join(o["text"] for o in cell["outputs"] if o["output_type"] == "stream" and o["name"] == "stdout")


def images(cell) -> int:
    return sum("image/png" in o.get("data", {}) for o in cell["outputs"])


def execute(name: str, root: Path, start: str, monkeypatch):
    """Run notebooks/<name> copied into ``root``/notebooks on a fresh kernel started in
    ``root`` (start = "root") or in ``root``/notebooks (start = "notebooks")."""
    folder = root / "notebooks"
    folder.mkdir()
    shutil.copy(NOTEBOOKS / name, folder / name)
    # The kernel's own inline backend shows the figures (ipykernel sets it unless MPLBACKEND says otherwise).
    monkeypatch.delenv("MPLBACKEND", raising=False)
    notebook = nbformat.read(folder / name, as_version=4)
    cwd = root if start == "root" else folder
    client = nbclient.NotebookClient(notebook, kernel_name="python3", timeout=600, record_timing=False,
                                     resources={"metadata": {"path": str(cwd)}})
    client.execute()  # raises CellExecutionError on the first cell that fails
    return notebook


def _cases():
    for name in NAMES:
        for start in ("root", "notebooks"):
            # The paper notebook takes about half a minute: from notebooks/ (where build.py runs it)
            # only in the slow selection.
            slow = name == "paper_figures.ipynb" and start == "notebooks"
            yield pytest.param(name, start, id=f"{name}-from-{start}", marks=[pytest.mark.slow] if slow else [])


def test_there_are_notebooks():
    assert {"quickstart.ipynb", "paper_figures.ipynb"} <= set(NAMES)


@pytest.mark.parametrize(("name", "start"), list(_cases()))
def test_notebook_runs_on_a_kernel_and_its_stored_outputs_are_current(name, start, tmp_path, monkeypatch):
    stored = nbformat.read(NOTEBOOKS / name, as_version=4)
    fresh = execute(name, tmp_path, start, monkeypatch)
    code = [(before, after) for before, after in zip(stored.cells, fresh.cells) if before.cell_type == "code"]
    assert code and all(before.execution_count for before, _ in code)  # stored executed
    for index, (before, after) in enumerate(code):
        assert not [o for o in after.outputs if o.output_type == "error"], f"code cell {index} failed"
        old, new = stdout(before).splitlines(), stdout(after).splitlines()
        # Every printed line must match except wall-clock timings.
        for line_before, line_after in zip(old, new):
            if not is_timing(line_before):
                assert line_before == line_after, f"code cell {index} prints differently"
        assert len(old) == len(new), f"code cell {index} prints {len(new)} lines, {len(old)} stored"
        assert images(before) == images(after), f"code cell {index} shows a different number of figures"
    # The figures the notebook says it saved exist, beside the notebook, and are not huge.
    saved = [m.group(1) for _, after in code for line in stdout(after).splitlines() if (m := SAVED.match(line))]
    for figure in saved:
        path = tmp_path / "notebooks" / figure
        assert path.is_file(), figure
        assert 10_000 < path.stat().st_size < MAX_FIGURE, f"{figure}: {path.stat().st_size} bytes"
    if name == "paper_figures.ipynb":
        assert len(saved) == 8 and all((NOTEBOOKS / figure).is_file() for figure in saved)  # and committed


def test_stored_notebooks_are_built_from_the_cells_of_build_py():
    """notebooks/build.py holds the cell sources: a notebook edited by hand, or build.py edited
    without a rebuild, fails here."""
    spec = importlib.util.spec_from_file_location("notebook_build", NOTEBOOKS / "build.py")
    build = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build)  # defines the cells; builds only when run as a script
    assert sorted(build.NOTEBOOKS) == NAMES
    for name, cells in build.NOTEBOOKS.items():
        stored = nbformat.read(NOTEBOOKS / name, as_version=4)
        assert [(c.cell_type, c.source) for c in stored.cells] == [(kind, source) for kind, source in cells], name
        assert stored.metadata["kernelspec"]["name"] == "python3"


def test_timing_lines_are_the_only_exemption():
    assert is_timing("tracking ok [ 0.5 -0. ] 12.3 ms")
    assert is_timing("notebook wall clock: 31.4 s")
    assert not is_timing("CF     6.0          2.3           +0.2           +0.4          2.7         +2.2  min gap 2.17 m")
    assert not is_timing("CF (car_following_braking): t_f 6.0 s, t_w 6.2 s, t_d 8.2 s; min gap human 2.17 m")
