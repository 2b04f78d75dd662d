"""Device ms per kernel of one technique on one device: a frame's launches summed per kernel, median of N frames.
  python bench/out/portability/kernel_ms.py DEVICE TECHNIQUE N REFLECTORS ['{"knob": value}']
(breakfast room size 0.1, eye 512x288, adaptive cube maps max 512: Table 1's frame at REFLECTORS; each
kernel: (median ms, launches in the last frame)). Intel's vectorizer off: CL_CONFIG_CPU_VECTORIZER_MODE=1."""
import sys, statistics, json, time, os, collections
os.environ.setdefault("EPR_TUNING", "off")
import epr, epr.device as D
dev = sys.argv[1]; tech = sys.argv[2]; n = int(sys.argv[3]); refl = int(sys.argv[4])
knobs = json.loads(sys.argv[5]) if len(sys.argv) > 5 else {}
scene = epr.load_scene("breakfast", generator={"reflectors": refl, "size": 0.1})
r = epr.Renderer(scene, technique=tech, adaptive=True, max_cube_res=512, device=dev, size=(512, 288), **knobs)
r.render(0, read_cubemaps=False)
evs = []
orig = D.Device.launch
def launch(self, kernel, *a, **k):
    ev = orig(self, kernel, *a, **k); evs.append((kernel.function_name, a[0], ev)); return ev
D.Device.launch = launch
tot = collections.defaultdict(list)
for i in range(n):
    evs.clear()
    r.render(i % 4, read_cubemaps=False)
    per = collections.Counter(); cnt = collections.Counter()
    for name, ni, ev in evs:
        ev.wait(); per[name] += (ev.profile.end - ev.profile.start) * 1e-6; cnt[name] += 1
    for k in per: tot[k].append(per[k])
print(dev[:10], tech, knobs, {k: (round(statistics.median(v), 1), cnt[k]) for k, v in sorted(tot.items(), key=lambda kv: -statistics.median(kv[1]))})
