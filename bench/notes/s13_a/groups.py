import numpy as np
d = np.load("/tmp/wta/frame0_1.npz")
pos, items, tris = d["pos"][:, :3], d["items"], d["tris"]
rx, ry, rw = d["rx"][:3], d["ry"][:3], d["rw"][:3]
W, H, near = float(d["w"]), float(d["h"]), float(d["near"])
n = len(tris); ni = (n + 7) // 8
pad = np.concatenate([tris, np.repeat(tris[-1:], ni * 8 - n, 0)])
q0, q1, q2 = (pos[pad[:, k]].astype(np.float32) for k in range(3))
f = np.einsum("ij,ij->i", np.cross(q1 - q0, q2 - q0), q0)
back = (f >= 0).reshape(ni, 8)
def clip(q): return q @ rx, q @ ry, q @ rw
X0, Y0, W0 = clip(q0); X1, Y1, W1 = clip(q1); X2, Y2, W2 = clip(q2)
out = ((W0 < near) & (W1 < near) & (W2 < near)) | ((X0 < 0) & (X1 < 0) & (X2 < 0)) | ((X0 > W * W0) & (X1 > W * W1) & (X2 > W * W2)) | ((Y0 < 0) & (Y1 < 0) & (Y2 < 0)) | ((Y0 > H * W0) & (Y1 > H * W1) & (Y2 > H * W2))
out = out.reshape(ni, 8)
# sphere cull approx
c, r = items[:, :3], items[:, 3]
lx, ly, lw = (np.linalg.norm(a) for a in (rx, ry, rw))
x, y, w = c @ rx, c @ ry, c @ rw
reach = np.linalg.norm(c, axis=1) + r
sph = (x + lx * r < -1e-5 * lx * reach) | (x - W * w - (lx + W * lw) * r > 1e-5 * (lx + W * lw) * reach) | (y + ly * r < -1e-5 * ly * reach) | (y - H * w - (ly + H * lw) * r > 1e-5 * (ly + H * lw) * reach) | (w + lw * r < near - 1e-5 * lw * reach)
sph &= np.isfinite(r)
print("groups", ni, "sphere-culled", sph.mean())
alive = ~sph
print("surviving groups", alive.sum())
print("  all-back among survivors", (back.all(1) & alive).sum() / alive.sum())
print("  all-back-or-out among survivors", ((back | out).all(1) & alive).sum() / alive.sum())
print("tri back frac among survivors", back[alive].mean(), "out", out[alive].mean())
# drawn (lanes live, ignoring box): 
live = ~(back | out)
print("live tris per surviving group", live[alive].sum() / alive.sum())
# group fully dead by back|out|nobox -> box test
sx0, sy0 = X0 / W0, Y0 / W0; sx1, sy1 = X1 / W1, Y1 / W1; sx2, sy2 = X2 / W2, Y2 / W2
ix = [np.rint(s * 256) for s in (sx0, sx1, sx2)]; iy = [np.rint(s * 256) for s in (sy0, sy1, sy2)]
minx, maxx = np.minimum.reduce(ix), np.maximum.reduce(ix); miny, maxy = np.minimum.reduce(iy), np.maximum.reduce(iy)
x0 = np.maximum(np.ceil((minx - 128) / 256), 0); x1 = np.minimum(np.floor((maxx - 128) / 256), W - 1)
y0 = np.maximum(np.ceil((miny - 128) / 256), 0); y1 = np.minimum(np.floor((maxy - 128) / 256), H - 1)
nobox = ((x0 > x1) | (y0 > y1)).reshape(ni, 8)
print("  all dead (back|out|nobox) among survivors", ((back | out | nobox).all(1) & alive).sum() / alive.sum())
print("  all nobox among survivors", (nobox.all(1) & alive).sum() / alive.sum())
print("live after box per surviving group", (~(back | out | nobox))[alive].sum() / alive.sum())
P0, P1, P2 = (pos[pad[:, k]].astype(np.float64) for k in range(3))
N = np.cross(P1 - P0, P2 - P0); nl = np.linalg.norm(N, axis=1)
Nu = (N / np.maximum(nl, 1e-300)[:, None]).reshape(ni, 8, 3)
a = Nu.sum(1); a /= np.maximum(np.linalg.norm(a, axis=1), 1e-300)[:, None]
cosang = np.einsum("gij,gj->gi", Nu, a).min(1)
alpha = np.arccos(np.clip(cosang, -1, 1))
D = np.linalg.norm(c, axis=1); u = c / D[:, None]
beta = np.arccos(np.clip((u * a).sum(1), -1, 1))
hmin = D * np.cos(np.minimum(beta + alpha, np.pi)) - r
cone = (hmin > 1e-5 * (D + r)) & alive & np.isfinite(r)
print("cone-culled among survivors", cone.sum() / alive.sum(), " (exact all-back %.3f)" % ((back.all(1) & alive).sum() / alive.sum()))
print("alpha quantiles deg", np.degrees(np.quantile(alpha[alive], [0.1, 0.5, 0.9, 0.99])))
# margin check: nmin vs L^2
Lmax = np.maximum.reduce([np.linalg.norm(P1 - P0, axis=1), np.linalg.norm(P2 - P0, axis=1), np.linalg.norm(P2 - P1, axis=1)]).reshape(ni, 8)
print("sliver ratio nmin/L^2 quantiles", np.quantile((nl.reshape(ni, 8) / Lmax**2).min(1)[alive], [0.001, 0.01, 0.1, 0.5]))
# sphere-box nobox test
fw, fh = W, H
wmin = w - lw * r
ok = wmin > near
xs = [(x + sx * lx * r) / (w + sw * lw * r) for sx in (-1, 1) for sw in (-1, 1)]
ys = [(y + sx * ly * r) / (w + sw * lw * r) for sx in (-1, 1) for sw in (-1, 1)]
xmin, xmax = np.minimum.reduce(xs), np.maximum.reduce(xs); ymin, ymax = np.minimum.reduce(ys), np.maximum.reduce(ys)
mg = 1.0 / 256
nocx = np.floor(xmax + mg - 0.5) < np.ceil(xmin - mg - 0.5)
nocy = np.floor(ymax + mg - 0.5) < np.ceil(ymin - mg - 0.5)
nob = ok & (nocx | nocy) & alive & np.isfinite(r)
print("sphere-nobox among survivors", nob.sum() / alive.sum())
print("either", (nob | cone).sum() / alive.sum())
print("proj radius px quantiles", np.quantile(((xmax - xmin) / 2)[alive & ok], [0.1, 0.5, 0.9]))
