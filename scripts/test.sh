#!/usr/bin/env bash
# The tests (the README's second command, and .ci/run's): a virtual
# environment made here (.venv, or $NSRL_VENV), the Python packages the
# tests use installed into it with the nsrl package built from
# crates/nsrl-py, then the Rust tests (their Gymnasium bridge runs the
# venv's python3) and the Python package's tests.
set -euo pipefail
cd "$(dirname "$0")/.."
# The Slurm tests start a one-node Slurm: as root on Debian/Ubuntu the
# packages are installed here; elsewhere install slurm-wlm and munge, or
# set NSRL_SKIP_SLURM=1.
if [ -z "${NSRL_SKIP_SLURM:-}" ] && ! command -v sbatch >/dev/null \
    && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    (export DEBIAN_FRONTEND=noninteractive
     apt-get update -qq && apt-get install -y -qq slurm-wlm munge >/dev/null)
fi
venv="${NSRL_VENV:-.venv}"
if [ ! -x "$venv/bin/python3" ]; then
    # Debian and Ubuntu: `apt-get install python3-venv` if this fails.
    python3 -m venv "$venv"
fi
VIRTUAL_ENV="$(cd "$venv" && pwd)"
export VIRTUAL_ENV PATH="$VIRTUAL_ENV/bin:$PATH" NSRL_PYTHON="$VIRTUAL_ENV/bin/python3"
python3 -m pip install -q -r python/requirements.txt -r python/requirements-test.txt
python3 -m pip install -q --no-build-isolation ./python
cargo test --workspace
python3 -m pytest -q python/tests
