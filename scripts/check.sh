#!/usr/bin/env bash
# Installs what the tests need and runs every check: Rust (fmt, clippy, tests,
# latency budget) and Python (ruff, mypy stubtest, pytest). Used by .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== install (Python test dependencies and the package, built by maturin)"
python3 -m pip install --quiet --disable-pip-version-check "maturin>=1.7,<2"
python3 -m pip install --quiet --disable-pip-version-check -e ".[test]"

echo "== cargo fmt"
cargo fmt --all --check
echo "== cargo clippy (workspace, including the binding crate)"
cargo clippy --workspace --all-targets --locked -- -D warnings
echo "== cargo test (default members: no Python needed)"
cargo test --locked

echo "== latency budget (release; fails only if an MPC step exceeds 10 % of the 3 ms period)"
cargo bench --locked -p rf-benches --bench latency_budget

echo "== ruff"
python3 -m ruff check python tests
python3 -m ruff format --check python tests
echo "== mypy stubtest (the hand-kept .pyi against the built module)"
python3 -m mypy.stubtest rackfeeder._rackfeeder --ignore-missing-stub
echo "== pytest"
python3 -m pytest -q
echo "== all checks passed"
