#!/usr/bin/env bash
# The Python binding's tests: build `import aec` (crates/aec-py) into a virtual environment in
# target/pyenv with maturin, then run its pytest suite. Needs python3 (>= 3.9) with venv and
# the PyPI registry (maturin, numpy, gymnasium, pytest, and matplotlib for the tutorial
# notebook's test, about 6 s of pip from its cache); part of the README's test command.
set -euo pipefail
cd "$(dirname "$0")/.."

venv=target/pyenv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
  "maturin>=1.7,<2" "numpy>=1.21" "gymnasium>=1.0" pytest matplotlib
# The Rust programs the tests run (the aec binary for a tiny trained run, the sparse coder's
# reference steps): after `cargo test --workspace` they are built already (the dev and test
# profiles are the same, Cargo.toml), so this is a no-op there.
cargo build --workspace --bins --examples --quiet
target=$(cargo metadata --format-version 1 --no-deps | "$venv/bin/python" -c \
  'import json, sys; print(json.load(sys.stdin)["target_directory"])')
export AEC_BIN="$target/debug/aec"
export AEC_REFERENCE_STEPS="$target/debug/examples/reference_steps"
# The module in the dev profile (optimised, debug assertions on).
(cd crates/aec-py && VIRTUAL_ENV="$PWD/../../$venv" PATH="$PWD/../../$venv/bin:$PATH" \
  maturin develop --quiet)
"$venv/bin/python" -m pytest crates/aec-py/tests -q

# The wheel as a user installs it: built by maturin (an abi3 wheel for CPython >= 3.9; the dev
# profile here, which reuses the build above; releases use `maturin build --release`), installed
# into a fresh virtual environment with only its declared dependencies, imported, and one
# environment step taken, so that a dependency missing from pyproject.toml fails here.
wheels="$target/wheels-ci"
rm -rf "$wheels"
(cd crates/aec-py && "$PWD/../../$venv/bin/maturin" build --quiet --out "$wheels")
# The source distribution (`pip install aec-*.tar.gz` builds it with cargo): it must carry every
# crate the module needs and a lock file that resolves without the network (cargo drops the
# lock's entries of the workspace crates the module does not need, so no `--locked`). Building
# the module from it is a full build (minutes): CONTRIBUTING.md "Releases" has that command.
(cd crates/aec-py && "$PWD/../../$venv/bin/maturin" sdist --out "$wheels" >/dev/null)
unpacked="$target/sdist-ci"
rm -rf "$unpacked"
mkdir -p "$unpacked"
tar -xzf "$wheels"/aec-*.tar.gz -C "$unpacked"
(cd "$unpacked"/aec-*/ && cargo metadata --offline --format-version 1 >/dev/null &&
  test -f pyproject.toml -a -f python/aec/__init__.py) ||
  { echo "the sdist $(ls "$wheels"/aec-*.tar.gz) does not resolve offline" >&2; exit 1; }
echo "the sdist of aec resolves offline with every crate it needs"

fresh="$target/pyenv-wheel"
rm -rf "$fresh"
python3 -m venv "$fresh"
"$fresh/bin/python" -m pip install --quiet --disable-pip-version-check "$wheels"/aec-*.whl
(cd / && "$fresh/bin/python" -c '
import aec, numpy
env = aec.BinocularEnv()
obs, info = env.reset(seed=1)
obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
assert numpy.isfinite(reward), reward
print("the wheel of aec", aec.__version__, "installs, imports and steps")
')
