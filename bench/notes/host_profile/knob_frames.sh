#!/bin/bash
# Frame device time of `epr render -t TECH` (the default scene) at fixed knobs, the knob sets given
# alternating, EPR_TUNING=off, PoCL's cache kept warm between runs: median total_ms of frames 1..N-1.
# Usage: knob_frames.sh RUNS TECH FRAMES "KNOBS A" "KNOBS B" ...   (KNOBS: epr render options)
runs=$1; t=$2; n=$3; shift 3
export POCL_CACHE_DIR=${POCL_CACHE_DIR:-/tmp/knob_frames_pocl}
for r in $(seq "$runs"); do
  for k in "$@"; do
    d=$(mktemp -d /tmp/kf.XXXX)
    EPR_TUNING=off .venv/bin/epr render -t "$t" $k --frames 0:$n --out "$d/f_%04d.png" --stats "$d/s.json" --quiet >/dev/null 2>&1
    python3 - "$d/s.json" "$t" "$k" "$r" <<'PY'
import json, statistics, sys, os
st = json.load(open(sys.argv[1]))
fr = st if isinstance(st, list) else st.get("frames", st)
ms = [f["total_ms"] for f in fr][1:]
print(f"run{sys.argv[4]} {sys.argv[2]} [{sys.argv[3]}] median {statistics.median(ms):.2f} ms of {len(ms)} frames "
      f"(min {min(ms):.2f}), load {os.getloadavg()[0]:.2f}")
PY
    rm -rf "$d"
  done
done
