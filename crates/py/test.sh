#!/bin/sh
# The Python package's tests: builds the package into the project-local virtual
# environment target/py-venv (never the system Python), builds the `flexmb` command line
# (the tests compare with it bit for bit), runs pytest. README's test command runs this
# after `cargo test --workspace`.
set -eu
root=$(cd "$(dirname "$0")/../.." && pwd)
venv="$root/target/py-venv"
py="${PYTHON:-python3}"
if [ ! -x "$venv/bin/python" ]; then
    "$py" -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --upgrade pip
# The package and its test extras (pytest, dask distributed, pandas, tqdm, scipy).
"$venv/bin/python" -m pip install -q "$root/crates/py[test]"
cargo build --release -q -p flexmb-cli --manifest-path "$root/Cargo.toml"
cd "$root/crates/py"
FLEXMB_CLI="${CARGO_TARGET_DIR:-$root/target}/release/flexmb" "$venv/bin/python" -m pytest -q tests
