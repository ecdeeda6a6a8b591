#!/usr/bin/env bash
# The reference engine for `vgnav bench --gpflow .venv-gpflow/bin/python`: GPflow 2.11 with CPU TensorFlow in a
# venv of its own (GPflow pins numpy < 2 and brings TensorFlow, which the workbench's venv must not get).
set -euo pipefail
cd "$(dirname "$0")/.."
python=${PYTHON:-python3}
[ -x .venv-gpflow/bin/python ] || "$python" -m venv .venv-gpflow
.venv-gpflow/bin/python -m pip install -q --upgrade pip
# TensorFlow 2.16 is the last built against numpy 1 (GPflow 2.11 needs numpy < 2; TF 2.22 on numpy 1.26 segfaults).
.venv-gpflow/bin/python -m pip install -q "gpflow>=2.11,<2.12" "tensorflow==2.16.2" "tensorflow-cpu==2.16.2" \
  "tf-keras>=2.16,<2.17" "tensorflow-probability>=0.24,<0.25" "numpy<2"
echo "installed: $(.venv-gpflow/bin/python -c 'import gpflow, tensorflow as tf; print("gpflow", gpflow.__version__, "| tensorflow", tf.__version__)' 2>/dev/null)"
