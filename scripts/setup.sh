#!/usr/bin/env bash
# Sets up the checkout's own virtual environment (.venv) and installs the project into it.
# A second run skips everything already done: the install is redone only when pyproject.toml
# changes. Sourced by ./run and ./test.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$here/.venv"
py="${PYTHON:-python3.11}"
command -v "$py" >/dev/null 2>&1 || py=python3
if [ ! -x "$venv/bin/python" ]; then
  echo "setup: creating $venv with $("$py" --version)" >&2
  "$py" -m venv "$venv"
fi
stamp="$venv/.flightdeck-installed"
want="$(sha256sum "$here/pyproject.toml" | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "setup: installing flightdeck-cosim and its dependencies (first run takes a minute)" >&2
  log="$venv/setup.log"
  if ! { "$venv/bin/python" -m pip install --disable-pip-version-check --upgrade pip &&
    "$venv/bin/python" -m pip install --disable-pip-version-check -e "$here[dev]"; } >"$log" 2>&1; then
    tail -n 30 "$log" >&2
    echo "setup: installing failed; the whole log is in $log" >&2
    exit 1
  fi
  echo "$want" >"$stamp"
  # the compiled kernels are part of the build: numba compiles the lever's 10 kHz kernel and
  # the powertrain's step once into their caches beside the sources, so no first run or test
  # pays it (a kernel edited later is compiled again on first use). A failed compile is not a
  # failed install: it is said, and the kernels compile on first use (the tests show why)
  echo "setup: compiling the lever's and the powertrain's kernels (numba, once)" >&2
  if ! "$venv/bin/python" -c "import powertrain.kernel
from lever.node import NodeParams, warm_up
warm_up(NodeParams())" >>"$log" 2>&1; then
    tail -n 30 "$log" >&2
    echo "setup: warning: compiling the kernels failed (the log is in $log); they compile on first use" >&2
  fi
fi
