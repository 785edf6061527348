"""The executed notebooks in notebooks/ still run, and what they show is what they print now."""

import contextlib
import io
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


def test_quickstart_notebook_runs_and_its_stored_outputs_are_current(monkeypatch):
    notebook = json.loads((NOTEBOOKS / "quickstart.ipynb").read_text(encoding="utf-8"))
    monkeypatch.setattr(plt, "show", lambda *a, **k: plt.close("all"))
    namespace: dict = {}
    code = [c for c in notebook["cells"] if c["cell_type"] == "code"]
    assert code and all(c["execution_count"] for c in code)  # stored executed
    for cell in code:
        buffer = io.StringIO()
        with contextlib.redirect_stdout(buffer):
            exec(compile("".join(cell["source"]), "notebook", "exec"), namespace)
        stored = "".join("".join(o["text"]) for o in cell["outputs"] if o["output_type"] == "stream")
        now = buffer.getvalue()
        # Every printed line must match except wall-clock timings.
        for before, after in zip(stored.splitlines(), now.splitlines()):
            if " ms" not in before:
                assert before == after
        assert len(stored.splitlines()) == len(now.splitlines())
