"""examples/watch_in_jupyter.ipynb runs cell by cell in a real Jupyter kernel (nbclient), and
tc.show puts the run's video, a plot and a simulation's frames into the notebook."""

import base64
import io
import os
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "examples" / "watch_in_jupyter.ipynb"

nbformat = pytest.importorskip("nbformat", reason="the dev extra has nbformat, nbclient and ipykernel")
nbclient = pytest.importorskip("nbclient", reason="the dev extra has nbformat, nbclient and ipykernel")


def png_of(output):
    import imageio.v3 as iio

    return np.asarray(iio.imread(io.BytesIO(base64.b64decode(output["data"]["image/png"]))))


def test_example_notebook_runs_and_shows_the_video_a_plot_and_frames(tmp_path, monkeypatch):
    from tcement.render import rendering_available

    ok, why = rendering_available()
    if not ok:
        pytest.skip(why)
    nb = nbformat.read(NOTEBOOK, as_version=4)
    params = next(c for c in nb.cells if c.cell_type == "code" and "DURATION =" in c.source)
    # the notebook's own parameter cell, shortened (the rest runs as written)
    params.source = (f"from pathlib import Path\nCONFIG = Path({str(ROOT / 'configs' / 'column_breaks_in_three.yaml')!r})\n"
                     f"DURATION = 0.12\nRESOLUTION = [320, 180]\nOUT = Path({str(tmp_path / 'nb')!r})")
    monkeypatch.setenv("PYTHONPATH", str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    outs = {i: c.get("outputs", []) for i, c in enumerate(nb.cells) if c.cell_type == "code"}
    errors = [o for os_ in outs.values() for o in os_ if o.get("output_type") == "error"]
    assert not errors, errors
    shown = [(i, o) for i, os_ in outs.items() for o in os_ if o.get("output_type") == "display_data"]
    kinds = [next(iter(k for k in o["data"] if k != "text/plain")) for _, o in shown]
    assert kinds == ["text/html", "image/png", "image/png", "image/png"], kinds
    video = shown[0][1]["data"]["text/html"]
    assert "<video" in video and "data:video/mp4;base64," in video  # embedded: plays from the saved notebook
    mp4 = base64.b64decode(re.search(r"base64,([A-Za-z0-9+/=]+)", video).group(1))
    assert mp4 == (tmp_path / "nb" / "column_breaks_in_three.mp4").read_bytes()
    plot = png_of(shown[1][1])
    assert plot.shape[0] > 100
    release, later = png_of(shown[2][1]), png_of(shown[3][1])
    assert release.shape[:2] == later.shape[:2] == (360, 640)  # tc.show(sim)'s default size
    assert not np.array_equal(release, later)  # the frame of the simulation as it is at each call
    stdout = "".join(o.get("text", "") for o in outs[max(outs)] if o.get("output_type") == "stream")
    assert "t = 0.30 s after the release" in stdout
