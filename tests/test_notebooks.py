"""The notebooks run top to bottom in a fresh kernel at the small size (PGAMR_NOTEBOOK_SMALL=1) and are stored
without outputs. calibrate_viscosity.ipynb has its own test (test_notebook.py)."""

import json
from pathlib import Path

import pytest
from helpers import FAST_COMPILE_FLAGS

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = ["quickstart", "paper_noh", "speed_vs_accuracy", "where_methods_fail"]

EXPECT = {
    "quickstart": ["l1_rho", "plateau", "shock_radius"],
    "paper_noh": ["zone 2", "plateau", "with heat flux", "without heat flux"],
    "speed_vs_accuracy": ["Pareto front", "weak scaling"],
    "where_methods_fail": ["123", "leblanc", "lax", "sedov", "stability map"],
}
"""Text each notebook must print: the parts a reader is promised."""


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_is_stored_without_outputs(name):
    nb = json.loads((ROOT / "notebooks" / f"{name}.ipynb").read_text())
    for cell in nb["cells"]:
        if cell["cell_type"] == "code":
            assert cell["outputs"] == [] and cell["execution_count"] is None


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs_at_small_size(name, monkeypatch, tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("PGAMR_NOTEBOOK_SMALL", "1")
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # the kernel imports this checkout's package
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    # compiling is most of a small notebook's time; a person's run keeps XLA's default optimisation
    monkeypatch.setenv("XLA_FLAGS", FAST_COMPILE_FLAGS)
    nb = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
    where = {"metadata": {"path": str(tmp_path)}}  # outputs the notebook writes go to a temporary folder
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources=where)
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not any(o.get("output_type") == "error" for o in outputs)
    text = "".join(o.get("text", "") for o in outputs).lower()
    for word in EXPECT[name]:
        assert word.lower() in text, word
    figures = sum("image/png" in o.get("data", {}) for o in outputs)
    assert figures >= 2, f"{name}: {figures} figures shown"
