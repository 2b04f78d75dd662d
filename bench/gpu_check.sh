#!/usr/bin/env bash
# Issue 6's GPU check, for a lent device machine: Table 1 at reduced frames and the kernel
# benches, through pyopencl on the GPU's OpenCL driver, written to OUT.
#   here:   bench/gpu_wheels.sh                      (once: wheels/ for what the machine lacks)
#   there:  run(carry=["wheels"], command="bench/gpu_check.sh $OUT wheels")
# Without WHEELS it installs from PyPI (for a machine that can reach it, or to try it on a CPU).
set -uo pipefail
out=${1:?usage: bench/gpu_check.sh OUT [WHEELS]}
wheels=${2:-}
cd "$(dirname "$0")/.."
mkdir -p "$out"
log="$out/gpu_check.log"
exec > >(tee -a "$log") 2>&1
venv=$(mktemp -d)/venv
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
        mkdir -p "$out/vendors" && echo "$lib" > "$out/vendors/nvidia.icd"
        export OCL_ICD_VENDORS="$out/vendors"
    fi
fi
epr="$venv/bin/epr"
nvidia-smi -L 2>/dev/null
"$epr" devices || { echo "gpu_check: no OpenCL device (see above)"; exit 1; }
# what the device layer's probes found on the default device, and the -D options every build gets
# (a portable path for anything the driver's compiler lacks: clang builtins, ctz, ...)
"$venv/bin/python" -c "import epr.device as d, epr.plan as p; x = d.default_device(); print(x.caps.describe()); print('features:', x.features.describe(), ' '.join(p.capability_options(x.features)))"
# every technique builds and renders on it with the default settings (a tiny frame each)
for t in mvr vir epr; do "$epr" render -t "$t" --size 64x48 --cube-res 32 --quiet --out "$out/render_$t.png" || echo "gpu_check: $t failed"; done
# the default device is the first GPU if there is one (epr devices marks it with *)
"$epr" bench table --size 0.1 --resolution 512x288 --frames 2 --warmup 1 --out-dir "$out/table"
"$epr" bench kernels --scale 1 --size 0.05 --iters 3 --warmup 1 --out-dir "$out/kernels"
"$epr" bench ablation --size 0.1 --resolution 512x288 --frames 2 --warmup 1 --out-dir "$out/ablation"
echo "gpu_check: done"
