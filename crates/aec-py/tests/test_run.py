"""aec.load_run: a run trained by the aec binary, as arrays; a broken run is a ValueError."""

import numpy as np
import pytest

import aec


def test_a_trained_run_reads_as_arrays(tiny_run):
    run = aec.load_run(tiny_run)
    assert run["seed"] == 1 and run["iteration"] == 160
    assert run["config"]["training"]["iterations"] == 160
    tests = run["tests"]
    assert set(tests) >= {"iteration", "trial", "vergence_error", "pan_error", "tilt_error"}
    assert np.array_equal(np.unique(tests["iteration"]), [0, 80, 160])
    assert len(run["metrics"]["iteration"]) == 160 // 20
    for scale in ("coarse", "fine"):
        atoms = run["dictionaries"][scale]
        assert atoms.shape == (256, 40) and atoms.dtype == np.float32
        np.testing.assert_allclose(np.linalg.norm(atoms, axis=0), 1.0, rtol=1e-5)
        snapshots = run["snapshots"][scale]
        assert snapshots.shape == (3, 256, 40)
        assert np.array_equal(snapshots[-1], atoms), "the last test point is the checkpoint"
    assert np.array_equal(run["snapshots"]["iterations"], [0, 80, 160])


def test_the_environment_runs_a_trained_model(tiny_run):
    env = aec.BinocularEnv(run=tiny_run, features=True, learn=False)
    obs, _ = env.reset(seed=1)
    assert obs["features"].shape == (80,)


def test_a_missing_run_or_file_is_a_value_error_naming_it(tmp_path, tiny_run):
    with pytest.raises(ValueError, match="nowhere"):
        aec.load_run(tmp_path / "nowhere")
    broken = tmp_path / "broken"
    broken.mkdir()
    for item in tiny_run.iterdir():
        if item.is_file() and item.name != "tests.csv":
            (broken / item.name).write_bytes(item.read_bytes())
    with pytest.raises(ValueError, match="tests.csv"):
        aec.load_run(broken)
