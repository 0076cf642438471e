"""docs/notebook.ipynb runs from top to bottom with the installed package (so it cannot rot)."""

import importlib.util
import os
import pathlib

import pytest

DOCS = pathlib.Path(__file__).resolve().parents[2] / "docs"


def test_the_notebook_runs(tmp_path):
    if not os.environ.get("CI"):  # CI installs it and must run this
        pytest.importorskip("matplotlib")
    spec = importlib.util.spec_from_file_location("run_notebook", DOCS / "run_notebook.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    figures = mod.run(DOCS / "notebook.ipynb", write=False, workdir=tmp_path)
    assert figures == 2
    assert (tmp_path / "study-white-room" / "metrics.json").is_file()
