"""The Python examples run: the tutorial notebook (every code cell, against a tiny trained run)
and write_video.py."""

import importlib.util
import json
import sys

import matplotlib
import pytest
from PIL import Image

from conftest import REPO

EXAMPLES = REPO / "examples" / "python"


def test_the_tutorial_notebook_runs_on_a_trained_run(tiny_run, monkeypatch):
    """Every code cell of examples/python/tutorial.ipynb, in order, in one namespace, as a
    Jupyter kernel runs them (matplotlib's Agg backend instead of the inline one): the
    tutorial cannot rot. `AEC_RUN` points it at the run, as a reader would."""
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    notebook = json.loads((EXAMPLES / "tutorial.ipynb").read_text())
    assert notebook["nbformat"] == 4
    cells = [c for c in notebook["cells"] if c["cell_type"] == "code"]
    assert len(cells) >= 6
    monkeypatch.setenv("AEC_RUN", str(tiny_run))
    monkeypatch.chdir(EXAMPLES)
    namespace = {}
    figures = 0
    for index, cell in enumerate(cells):
        assert not cell["outputs"], f"code cell {index} has outputs: clear them before committing"
        exec(compile("".join(cell["source"]), f"tutorial.ipynb, code cell {index}", "exec"), namespace)
        figures += len(plt.get_fignums())
        plt.close("all")
    assert figures == 6, "a figure per plotting cell"
    assert namespace["run"]["iteration"] == 160
    # What the text says of section 5: the coder's error is the environment's for that frame.
    fine = namespace["info"]["reconstruction_errors"][namespace["fine"]]
    assert namespace["code"]["error"] == pytest.approx(fine, rel=1e-5)


def _write_video():
    spec = importlib.util.spec_from_file_location("write_video", EXAMPLES / "write_video.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_write_video_writes_the_rendered_frames_as_a_gif(tiny_run, tmp_path):
    out = tmp_path / "eyes.gif"
    assert _write_video().main(["--run", str(tiny_run), "--steps", "25", "--out", str(out)]) == 0
    gif = Image.open(out)
    # 25 steps of a 20-step interval: 1 + 20 steps, a reset, 4 steps.
    assert gif.n_frames == 26 and gif.size == (480, 160)
    assert gif.info["duration"] == 100


def test_write_video_skips_clearly_without_a_writer(tmp_path, monkeypatch, capsys):
    for name in ("PIL", "imageio", "imageio_ffmpeg"):
        monkeypatch.setitem(sys.modules, name, None)  # import fails
    for out, needed in ((tmp_path / "eyes.gif", "pip install pillow"),
                        (tmp_path / "eyes.mp4", "pip install 'imageio[ffmpeg]'")):
        assert _write_video().main(["--out", str(out)]) == 0
        message = capsys.readouterr().err
        assert "skipped" in message and needed in message, message
        assert not out.exists()
