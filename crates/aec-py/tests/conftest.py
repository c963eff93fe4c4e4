"""Shared fixtures: the repository, the Rust reference of the sparse coder, a tiny trained run."""

import os
import pathlib
import subprocess

import pytest

import aec

REPO = pathlib.Path(__file__).resolve().parents[3]

# A model that trains in seconds: the library's `tiny` preset (ExperimentConfig::tiny(), `aec
# config --preset tiny`) with a test point in the middle of its 160 iterations.
TINY_CONFIG = aec.config_toml(preset="tiny", overrides={"training.test_points": 2})


def rust(variable, cargo_args, *args):
    """Runs a Rust program of the repository: the executable in the environment variable
    `variable` (scripts/test-python.sh sets it to what `cargo test --workspace` built), else
    through `cargo run -q CARGO_ARGS --`."""
    executable = os.environ.get(variable)
    command = [executable, *args] if executable else ["cargo", "run", "-q", *cargo_args, "--", *args]
    subprocess.run(command, cwd=REPO, check=True)


@pytest.fixture(scope="session")
def reference_steps(tmp_path_factory):
    """The Rust coder's first three steps at seed 3 (aec-sparse's example `reference_steps`)."""
    out = tmp_path_factory.mktemp("reference")
    rust("AEC_REFERENCE_STEPS", ["-p", "aec-sparse", "--example", "reference_steps"], str(out), "3")
    return out


@pytest.fixture(scope="session")
def tiny_config(tmp_path_factory):
    path = tmp_path_factory.mktemp("config") / "tiny.toml"
    path.write_text(TINY_CONFIG)
    return path


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory, tiny_config):
    """A run trained by the `aec` binary on the tiny configuration (seed 1, 160 iterations)."""
    out = tmp_path_factory.mktemp("runs") / "tiny"
    rust("AEC_BIN", ["--bin", "aec"], "train", "--quiet", "--config", str(tiny_config), "--seed", "1", "--out", str(out))
    return out
