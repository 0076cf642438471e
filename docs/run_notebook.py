"""Runs docs/notebook.ipynb's code cells in order in one namespace, as Jupyter would, without
Jupyter: each cell's printed output and figures are collected. With --write the outputs go
back into the notebook (figures as PNG), so that it reads with its results; without, the
notebook file is left as it is. Exits non-zero if a cell raises.

    python3 docs/run_notebook.py [--write] [--workdir DIR]
"""
import argparse
import base64
import contextlib
import io
import json
import os
import pathlib
import sys


def run(path: pathlib.Path, write: bool, workdir: pathlib.Path) -> int:
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib.pyplot as plt

    nb = json.loads(path.read_text())
    ns: dict = {"__name__": "__main__"}
    workdir.mkdir(parents=True, exist_ok=True)
    old = os.getcwd()
    os.chdir(workdir)
    figures = 0
    try:
        count = 0
        for cell in nb["cells"]:
            if cell["cell_type"] != "code":
                continue
            count += 1
            src = "".join(cell["source"])
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                exec(compile(src, f"<cell {count}>", "exec"), ns)
            outputs = []
            if out.getvalue():
                outputs.append({"output_type": "stream", "name": "stdout",
                                "text": out.getvalue().splitlines(keepends=True)})
            for num in plt.get_fignums():
                buf = io.BytesIO()
                plt.figure(num).savefig(buf, format="png", dpi=80)
                outputs.append({"output_type": "display_data", "metadata": {},
                                "data": {"image/png": base64.b64encode(buf.getvalue()).decode(),
                                         "text/plain": ["<Figure>"]}})
                figures += 1
            plt.close("all")
            cell["outputs"] = outputs
            cell["execution_count"] = count
            sys.stderr.write(out.getvalue())
    finally:
        os.chdir(old)
    if write:
        path.write_text(json.dumps(nb, indent=1) + "\n")
    print(f"ran {path.name}: {figures} figures", file=sys.stderr)
    return figures


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--notebook", default=str(pathlib.Path(__file__).with_name("notebook.ipynb")))
    ap.add_argument("--workdir", default="notebook-run")
    a = ap.parse_args()
    run(pathlib.Path(a.notebook), a.write, pathlib.Path(a.workdir))


if __name__ == "__main__":
    main()
