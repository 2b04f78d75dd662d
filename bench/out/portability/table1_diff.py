import numpy as np, epr
scene = epr.load_scene("breakfast", generator={"reflectors": 20, "size": 0.1})
for tech in ("mvr", "vir", "epr"):
    fr = [epr.Renderer(scene, technique=tech, adaptive=True, max_cube_res=512, device=d, size=(512, 288)).render(0, read_cubemaps=True)
          for d in ("portable computing language", "Intel(R) OpenCL")]
    a, b = fr
    px = int((a.image != b.image).any(axis=2).sum())
    tex = sum(int((x != y).sum()) for x, y in zip(a.cubemaps, b.cubemaps)); n = sum(x.size for x in a.cubemaps)
    print(f"{tech}: image pixels differing {px} of {a.image.shape[0]*a.image.shape[1]}, max |diff| {float(np.abs(a.image-b.image).max())}; cube-map texels differing {tex} of {n}", flush=True)
