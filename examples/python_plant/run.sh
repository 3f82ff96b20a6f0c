#!/bin/sh
# Starts the Python plant (plant.py) with the example's virtual environment, passing on every
# argument: the program for `rcdpr launch --role-exec plant=examples/python_plant/run.sh`.
# The interpreter is $RCDPR_PYTHON if set, else examples/python_plant/.venv/bin/python (made
# by the README's first command). `exec`, so the launcher's child is the Python process
# itself (its parent stays the launcher: PR_SET_PDEATHSIG and the parent check hold).
here=$(cd "$(dirname "$0")" && pwd)
python=${RCDPR_PYTHON:-$here/.venv/bin/python}
if [ ! -x "$python" ]; then
  echo "error: plant (python): no interpreter at $python; make the environment first:" >&2
  echo "  python3 -m venv $here/.venv && $here/.venv/bin/pip install -r $here/requirements.txt" >&2
  exit 2
fi
exec "$python" "$here/plant.py" "$@"
