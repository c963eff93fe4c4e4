#!/usr/bin/env bash
# The Python binding's tests: build `import aec` (crates/aec-py) into a virtual environment in
# target/pyenv with maturin, then run its pytest suite. Needs python3 (>= 3.9) with venv and
# the PyPI registry (maturin, numpy, gymnasium, pytest); part of the README's test command.
set -euo pipefail
cd "$(dirname "$0")/.."

venv=target/pyenv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
  "maturin>=1.7,<2" "numpy>=1.21" "gymnasium>=1.0" pytest
# The dev profile (optimised, debug assertions on; Cargo.toml): after `cargo test --workspace`
# the dependencies, the aec binary and the Rust reference example the tests run are built.
(cd crates/aec-py && VIRTUAL_ENV="$PWD/../../$venv" PATH="$PWD/../../$venv/bin:$PATH" \
  maturin develop --quiet)
"$venv/bin/python" -m pytest crates/aec-py/tests -q
