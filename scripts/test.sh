#!/usr/bin/env bash
# The test suite, exactly what CI runs (.ci/run): the Rust suite (`cargo test --workspace`) and
# the Python binding's (scripts/test-python.sh: the module's build, pytest, the wheel).
#
# Once the Rust test build is done the two run side by side: the Rust tests leave much of the
# second core idle (a test binary's last long tests run alone), and the Python part's build of
# pyo3 and the module is mostly serial. Cargo holds its build-directory lock only while it
# builds, so the Python part's builds do not wait for the Rust tests. The Python part's output
# is printed after the Rust tests'. Exit status: that of the first part that failed.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo test --workspace --no-run

python_log=$(mktemp)
scripts/test-python.sh >"$python_log" 2>&1 &
python=$!
trap 'kill "$python" 2>/dev/null || true; rm -f "$python_log"' EXIT

rust_status=0
cargo test --workspace || rust_status=$?

python_status=0
wait "$python" || python_status=$?
echo "--- scripts/test-python.sh (exit status $python_status)"
cat "$python_log"

if [ "$rust_status" -ne 0 ]; then
  echo "cargo test --workspace failed (exit status $rust_status)" >&2
  exit "$rust_status"
fi
exit "$python_status"
