#!/bin/bash
# A cold first `epr render` (fresh XDG_CACHE_HOME and POCL_CACHE_DIR) per technique, tuning measured
# and off, the checkouts given alternating: its wall, the measurement's seconds and the knobs it chose.
# Usage (from a checkout's root): cold_render.sh RUNS "TECHS" CHECKOUT... [EXTRA epr render ARGS via $ARGS]
runs=$1; techs=$2; shift 2
for r in $(seq "$runs"); do
  for t in $techs; do
    for co in "$@"; do
      for mode in off measure; do
        d=$(mktemp -d /tmp/cold.XXXX)
        s=$(date +%s.%N)
        ( cd "$co" && XDG_CACHE_HOME=$d/xdg POCL_CACHE_DIR=$d/pocl EPR_TUNING=$mode \
            .venv/bin/epr render -t "$t" $ARGS --out "$d/f.png" --stats "$d/s.json" >"$d/log" 2>&1 )
        rc=$?
        e=$(date +%s.%N)
        info=$(python3 - "$d/s.json" <<'PY'
import json, sys
try:
    st = json.load(open(sys.argv[1]))
except Exception as e:
    print("no stats", e); sys.exit()
f = st[0] if isinstance(st, list) else st.get("frames", [st])[0] if isinstance(st, dict) else st
p = f.get("plan") or f.get("stats", {}).get("plan")
m = (p or {}).get("measured") or {}
k = {n: v["value"] for n, v in p["knobs"].items() if n in ("work_group", "raster_lanes", "splat_lanes")}
print(f"measured_s={m.get('seconds')} knobs={k} srcs={[p['knobs'][n]['source'] for n in k]} frame_ms={f.get('total_ms')}")
PY
)
        printf "%s run%s %-4s %-18s %-8s rc=%s wall=%.1f s load=%s %s\n" "$(date -u +%H:%M:%S)" "$r" "$t" "$co" "$mode" "$rc" \
          "$(echo "$e - $s" | bc)" "$(cut -d' ' -f1 /proc/loadavg)" "$info"
        rm -rf "$d"
      done
    done
  done
done
