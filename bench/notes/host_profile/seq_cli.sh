#!/bin/bash
# `epr render SCENE -t epr --adaptive --frames 0:24` to PNG, the old checkout's code (PYTHONPATH)
# and this tree's alternating, RUNS times each; per run the rendering phase's wall (the progress
# line "rendering: done, 24/24 frames in X s") against the sum of the frames' stats total_ms, read
# from the frames' sidecars (DIR/.epr/*.json; no --stats, as the issue's command). STATS=1 adds --stats.
# Usage (repository root): bench/notes/host_profile/seq_cli.sh OLD_CHECKOUT RUNS SCENE [SIZE] [OUTDIR]
old=$1; runs=$2; scene=$3; size=${4:+--size $4}; out=${5:-/tmp/seq_cli}
for i in $(seq 1 "$runs"); do
  order="old new"; [ $((i % 2)) = 0 ] && order="new old"
  for m in $order; do
    pp=""; [ "$m" = old ] && pp="$old/host"
    d=$out/$m$i; rm -rf "$d"; mkdir -p "$d"
    PYTHONPATH=$pp EPR_TUNING=off .venv/bin/epr render "$scene" -t epr --adaptive --frames 0:24 $size \
      --out "$d/f_%04d.png" ${STATS:+--stats "$d/stats.json"} > "$d/log" 2>&1
    wall=$(tr '\r' '\n' < "$d/log" | grep -o "rendering: done, 24/24 frames in [0-9.]* s" | grep -o "[0-9.]* s$" | tr -d ' s')
    .venv/bin/python - "$d" "$wall" "$m" "$i" <<'PY'
import glob, json, os, sys
frames = sorted((json.load(open(p)) for p in glob.glob(os.path.join(sys.argv[1], ".epr", "*.json"))),
                key=lambda st: st["frame"])
assert len(frames) == 24
wall, dev = float(sys.argv[2]), sum(f["total_ms"] for f in frames) / 1e3
dev1 = sum(f["total_ms"] for f in frames[1:]) / 1e3
print(f"{sys.argv[3]} run {sys.argv[4]}: {24 / wall:.2f} frames/s, device time allows {24 / dev:.2f}: {dev / wall:.3f}x "
      f"(frame 0: {frames[0]['total_ms']:.0f} ms on the device); load {os.getloadavg()[0]:.2f}")
PY
  done
done
