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
