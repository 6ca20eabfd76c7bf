#!/usr/bin/env bash
# Sets up the benchmark peers (not needed for the tests):
# - CHOLMOD from Python (scikit-sparse against Debian's SuiteSparse), SciPy as fallback,
#   in .venv-bench/ (recipe: shared/bench/cholmod.md).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "$(id -u)" -ne 0 ]; then sudo=sudo; else sudo=; fi
if ! dpkg -s libsuitesparse-dev libopenblas-dev >/dev/null 2>&1; then
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq libsuitesparse-dev libopenblas-dev
fi
if [ ! -x .venv-bench/bin/python ]; then
  python3 -m venv .venv-bench
fi
.venv-bench/bin/pip install -q "numpy<2" "scipy<1.14" "cython<3" setuptools wheel
.venv-bench/bin/pip install -q --no-build-isolation "scikit-sparse==0.4.12" \
  || echo "scikit-sparse did not build: the flow benchmark falls back to SciPy's spsolve" >&2
.venv-bench/bin/python -c "import scipy; print('scipy', scipy.__version__)"
.venv-bench/bin/python -c "import sksparse.cholmod; print('scikit-sparse CHOLMOD ok')" || true
