#!/usr/bin/env bash
# The reference engine for `vgnav bench --gpflow .venv-gpflow/bin/python`: GPflow 2.11 with CPU TensorFlow in a
# venv of its own (GPflow pins numpy < 2 and brings TensorFlow, which the workbench's venv must not get).
set -euo pipefail
cd "$(dirname "$0")/.."
python=${PYTHON:-python3}
[ -x .venv-gpflow/bin/python ] || "$python" -m venv .venv-gpflow
.venv-gpflow/bin/python -m pip install -q --upgrade pip
.venv-gpflow/bin/python -m pip install -q "gpflow>=2.11,<2.12" "tensorflow-cpu>=2.16" "tf-keras"
echo "installed: $(.venv-gpflow/bin/python -c 'import gpflow, tensorflow as tf; print("gpflow", gpflow.__version__, "| tensorflow", tf.__version__)' 2>/dev/null)"
