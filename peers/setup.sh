#!/bin/sh
# Creates the project-local Python environment of the peer codes, target/peers-venv, with
# peers/requirements.txt (Exudyn, numpy, scipy), and checks that they import. Never
# touches the system Python's packages. `cargo xtask bench flex|mbd` create the same
# environment on first use.
#
#   sh peers/setup.sh            # then: target/peers-venv/bin/python peers/crosscode.py
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
venv="$root/target/peers-venv"
py="${PYTHON:-python3}"
if [ ! -x "$venv/bin/python" ]; then
    echo "creating $venv"
    "$py" -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q -r "$root/peers/requirements.txt"
"$venv/bin/python" -c "import exudyn, numpy, scipy; print('exudyn', exudyn.__version__, 'numpy', numpy.__version__, 'scipy', scipy.__version__)"
echo "peer Python: $venv/bin/python"
