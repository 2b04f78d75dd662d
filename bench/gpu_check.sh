#!/usr/bin/env bash
# The GPU check, for a lent device machine: the device's probes and kernel plan, its measured
# tuning (how long it took, what it chose, the same bits as the device defaults), every technique
# rendering, Table 1 at reduced frames, the kernel benches and the ablation, through pyopencl on
# the GPU's OpenCL driver.
#   here:   bench/gpu_wheels.sh                      (once: wheels/ for what the machine lacks)
#   there:  run(carry=["wheels"], command="bench/gpu_check.sh $OUT wheels")
# Without WHEELS it installs from PyPI (for a machine that can reach it, or to try it on a CPU).
# What comes back is at most 8 files: OUT gets the log, the tuning cache file and the benches'
# markdown; everything else is written to a scratch directory.
set -uo pipefail
out=${1:?usage: bench/gpu_check.sh OUT [WHEELS]}
wheels=${2:-}
cd "$(dirname "$0")/.."
mkdir -p "$out"
log="$out/gpu_check.log"
exec > >(tee -a "$log") 2>&1
scratch=$(mktemp -d)
venv="$scratch/venv"
python3 -m venv --system-site-packages "$venv" || exit 1
if [ -n "$wheels" ]; then
    "$venv/bin/pip" install -q --no-index --find-links "$wheels" --no-deps "$wheels"/*.whl &&
    "$venv/bin/pip" install -q --no-index --no-deps --no-build-isolation -e . || exit 1
else
    "$venv/bin/pip" install -q -e '.[bench]' || exit 1
fi
# a driver that ships libnvidia-opencl without an ICD file: point the loader at the library
if ! ls /etc/OpenCL/vendors/*.icd > /dev/null 2>&1 && [ -z "${OCL_ICD_VENDORS:-}" ]; then
    lib=$(ldconfig -p 2>/dev/null | awk '/libnvidia-opencl\.so\.1/ {print $NF; exit}')
    [ -z "$lib" ] && lib=$(find /usr/local/nvidia /usr/lib /usr/lib64 -name 'libnvidia-opencl.so.1' 2>/dev/null | head -1)
    if [ -n "$lib" ]; then
        mkdir -p "$scratch/vendors" && echo "$lib" > "$scratch/vendors/nvidia.icd"
        export OCL_ICD_VENDORS="$scratch/vendors"
    fi
fi
epr="$venv/bin/epr"
py="$venv/bin/python"
# the measured tuning's cache lives in the scratch directory: a fresh measurement on this machine
export XDG_CACHE_HOME="$scratch/cache"
date -u
nvidia-smi -L 2>/dev/null
"$epr" devices || { echo "gpu_check: no OpenCL device (see above)"; exit 1; }
# what the device layer's probes found on the default device, and the -D options every build gets
# (a portable path for anything the driver's compiler lacks: clang builtins, ctz, ...)
"$py" -c "import epr.device as d, epr.plan as p; x = d.default_device(); print(x.caps.describe()); print('features:', x.features.describe(), ' '.join(p.capability_options(x.features)))"
# the measured tuning: measured now (its wall time is printed with the plan), then read back
SECONDS=0
EPR_TUNING=remeasure "$epr" devices --plan || echo "gpu_check: devices --plan failed"
echo "gpu_check: devices --plan with the measurement took ${SECONDS} s wall"
cp "$XDG_CACHE_HOME"/epr/tuning/*.json "$out/tuning.json" 2>/dev/null || echo "gpu_check: no tuning cache file"
# the measured plan renders the same image and cube-map bits as the device's defaults
"$py" - <<'EOF' || echo "gpu_check: the same-bits check failed"
import numpy as np
import epr
from epr import autotune
from epr.tuning import KNOBS
scene = epr.load_scene("breakfast", generator={"reflectors": 5, "size": 0.05}, camera={"resolution": [256, 144]})
for t in ("mvr", "vir", "epr"):
    measured = epr.Renderer(scene, t, cube_res=128)
    defaults = {n: KNOBS[n].default_on(measured.device.caps) for n in autotune.MEASURED}
    default = epr.Renderer(scene, t, cube_res=128, **defaults)
    a, b = measured.render(0), default.render(0)
    same = np.array_equal(a.image.view(np.uint32), b.image.view(np.uint32)) and \
        all(np.array_equal(x, y) for x, y in zip(a.cubemaps, b.cubemaps))
    plan = {n: (measured.plan.values[n], measured.plan.sources[n]) for n in autotune.MEASURED}
    print(f"gpu_check: {t}: measured {plan} vs defaults {defaults}: {'same bits' if same else 'BITS DIFFER'}; "
          f"device ms {a.stats['total_ms']:.2f} measured, {b.stats['total_ms']:.2f} defaults (one frame each)")
EOF
# every technique builds and renders on it with the default settings (a tiny frame each)
for t in mvr vir epr; do
    "$epr" render -t "$t" --size 64x48 --cube-res 32 --quiet --out "$scratch/render_$t.png" || echo "gpu_check: $t failed"
done
# the default device is the first GPU if there is one (epr devices marks it with *); its measured plan
"$epr" bench table --size 0.1 --resolution 512x288 --frames 2 --warmup 1 --out-dir "$scratch/table" &&
    cp "$scratch/table/table.md" "$out/table.md"
"$epr" bench kernels --scale 1 --size 0.05 --iters 3 --warmup 1 --out-dir "$scratch/kernels" &&
    cp "$scratch/kernels/kernels.md" "$out/kernels.md"
"$epr" bench ablation --size 0.1 --resolution 512x288 --frames 2 --warmup 1 --out-dir "$scratch/ablation" &&
    cp "$scratch/ablation/ablation.md" "$out/ablation.md"
echo "gpu_check: done"
