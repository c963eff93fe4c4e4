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


def _copy_run(source, target):
    target.mkdir()
    for item in source.iterdir():
        if item.is_file():
            (target / item.name).write_bytes(item.read_bytes())
    return target


def test_a_foreign_checkpoint_is_a_value_error_naming_the_file(tmp_path, tiny_run, tiny_config):
    """issue 28 items 3 and 5: a checkpoint of another run (seed 2, copied with its seed file)
    does not cover this run's rows; nor does the checkpoint cover an edited value."""
    from conftest import rust

    other = tmp_path / "other"
    rust("AEC_BIN", ["--bin", "aec"], "train", "--quiet", "--config", str(tiny_config),
         "--seed", "2", "--out", str(other))
    mixed = _copy_run(tiny_run, tmp_path / "mixed")
    for name in ("checkpoint.bin", "seed"):
        (mixed / name).write_bytes((other / name).read_bytes())
    with pytest.raises(ValueError, match=r"metrics\.csv is not the file this run wrote"):
        aec.load_run(mixed)
    edited = _copy_run(tiny_run, tmp_path / "edited")
    lines = (edited / "tests.csv").read_text().splitlines(keepends=True)
    fields = lines[1].split(",")
    fields[-1] = "12345\n"
    lines[1] = ",".join(fields)
    (edited / "tests.csv").write_text("".join(lines))
    with pytest.raises(ValueError, match=r"tests\.csv is not the file this run wrote"):
        aec.load_run(edited)


def test_an_edited_config_is_a_value_error_naming_the_key(tmp_path, tiny_run):
    """issue 28 item 6: every reader checks config.toml against the checkpoint."""
    edited = _copy_run(tiny_run, tmp_path / "edited-config")
    lines = (edited / "config.toml").read_text().splitlines()
    start = lines.index("[textures]")
    seed = next(i for i in range(start + 1, len(lines)) if lines[i].startswith("seed = "))
    lines[seed] = "seed = 601"
    (edited / "config.toml").write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"textures\.seed changed"):
        aec.load_run(edited)


def test_an_evaluation_reads_as_a_run_with_its_source_dictionaries(tmp_path, tiny_run):
    """issue 32: aec.load_run(EVAL) gives its tests and the source run's dictionaries."""
    from conftest import rust

    overrides = tmp_path / "narrow.toml"
    overrides.write_text('[world.stimulus]\nshape = { kind = "plane", width = 0.3 }\n')
    out = tmp_path / "eval"
    rust("AEC_BIN", ["--bin", "aec"], "evaluate", "--quiet", str(tiny_run),
         "--config", str(overrides), "--out", str(out))
    run = aec.load_run(out)
    source = aec.load_run(tiny_run)
    assert run["evaluation"]["source_iteration"] == 160
    assert np.array_equal(np.unique(run["tests"]["iteration"]), [160])
    assert len(run["metrics"]["iteration"]) == 0
    for scale in ("coarse", "fine"):
        assert np.array_equal(run["dictionaries"][scale], source["dictionaries"][scale])
