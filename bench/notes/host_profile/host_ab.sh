#!/bin/bash
# A/B of EPR render()'s host side: an old checkout (with its own venv: an editable install maps
# epr.kernels to its own tree) against this tree, alternating processes, two rounds, both views.
# Usage (repository root): bench/notes/host_profile/host_ab.sh OLD_CHECKOUT
old=$1
here=$(cd "$(dirname "$0")" && pwd)
for round in 1 2; do
  for side in old new; do
    if [ "$side" = old ]; then py=$old/.venv/bin/python; b=$old/bench; else py=.venv/bin/python; b=bench; fi
    for view in table1 closeup; do
      echo -n "$side round$round "; PYTHONPATH=$b EPR_TUNING=off "$py" "$here/host_cpu.py" $view
    done
  done
done
