"""The OpenGL peer: dynamic cube maps rendered the way a user would without epr.

OpenGL 4.5 core through moderngl on a headless EGL context (Mesa's llvmpipe on a CPU machine, the
vendor driver where there is a GPU). Static geometry is uploaded once, one VBO + IBO per object in
object-local coordinates; every frame each object is moved by a model-matrix uniform and shaded
in the vertex shader (Gouraud: per-vertex diffuse + ambient from one point light, the formula of
epr's kernels/shade.cl). Each reflector's cube map is six passes, one per face in GL order
+X, -X, +Y, -Y, +Z, -Z, 90 degree fov, with

- object-level frustum culling: an object whose bounding sphere lies outside a face's frustum is
  not drawn in that pass (the reflector's own object is never drawn into its cube map), and
- back-face culling (GL_CULL_FACE): front faces wind counter-clockwise seen from outside.

Each pass writes the Euclidean distance from the cube center to a float32 color attachment (R32F)
and the interpolated vertex color to an RGBA8 one, with an ordinary 24-bit depth buffer deciding
visibility. A reflector's six faces are viewports of one (6 res) x res atlas; face f's texel
[row t][column s] follows the GL spec's cube-map table (s = (sc/|ma| + 1)/2, t = (tc/|ma| + 1)/2),
so its images compare texel by texel with epr's cube maps and upload to GL_TEXTURE_CUBE_MAP.

The y flip: the projection maps t to window y directly (row t of the face is window row y = t),
and glReadPixels returns rows bottom-up (window y = 0 first), so the bytes read back are already
in [t][s] order: no flip. Because the GL cube-map table is left-handed for some faces, the window
winding of a front face depends on the face: front_face is 'ccw' where the face's axis matrix has
determinant -1 (a standard right-handed camera looking down -z) and 'cw' where it is +1.

Depends on numpy and moderngl only (nothing from epr), so it is also a stand-alone example.
Timing: per cube map a GL timer query (GL_TIME_ELAPSED) around its clear + six passes, and the
wall clock between two glFinish calls.
"""

from __future__ import annotations

import math
import time

import numpy as np

# Per face, rows (sc, tc, ma) with (sc, tc, ma) = AXES[f] @ d: the GL spec's cube-map table
# (major axis +x: sc = -z, tc = -y; -x: +z, -y; +y: +x, +z; -y: +x, -z; +z: +x, -y; -z: -x, -y).
GL_CUBE_AXES = np.array([
    [[0, 0, -1], [0, -1, 0], [1, 0, 0]],
    [[0, 0, 1], [0, -1, 0], [-1, 0, 0]],
    [[1, 0, 0], [0, 0, 1], [0, 1, 0]],
    [[1, 0, 0], [0, 0, -1], [0, -1, 0]],
    [[1, 0, 0], [0, -1, 0], [0, 0, 1]],
    [[-1, 0, 0], [0, -1, 0], [0, 0, -1]],
], dtype=np.float64)

NEAR_FRACTION = 1e-3  # near plane as a fraction of the far plane: 24-bit depth resolves ~6e-5 relative

VERTEX_SHADER = """
#version 450 core
layout(location = 0) in vec3 in_pos;   // object-local position
layout(location = 1) in vec3 in_nrm;   // object-local unit normal
uniform mat4 model_rel;   // object-local -> world, relative to the cube center
uniform mat3 nmat;        // inverse transpose of model_rel's 3x3
uniform mat4 proj;        // cube-center-relative world -> clip, one per face
uniform vec3 albedo;
uniform vec3 light_rel;   // light position relative to the cube center
uniform vec3 light_color;
uniform float ambient;
out vec3 v_rel;
out vec3 v_color;
void main() {
    vec4 wp = model_rel * vec4(in_pos, 1.0);
    vec3 n = nmat * in_nrm;
    float len = length(n);
    n = len > 0.0 ? n / len : vec3(0.0);        // a zero normal shades as ambient only
    vec3 l = light_rel - wp.xyz;
    float ll = length(l);
    float lambert = ll > 0.0 ? max(dot(n, l / ll), 0.0) : 0.0;
    v_color = albedo * light_color * (ambient + (1.0 - ambient) * lambert);
    v_rel = wp.xyz;
    gl_Position = proj * wp;
}
"""

FRAGMENT_SHADER = """
#version 450 core
in vec3 v_rel;
in vec3 v_color;
layout(location = 0) out float out_dist;  // R32F: Euclidean distance from the cube center
layout(location = 1) out vec4 out_color;  // RGBA8: Gouraud color
void main() {
    out_dist = length(v_rel);
    out_color = vec4(v_color, 1.0);
}
"""


class PeerUnavailable(RuntimeError):
    """moderngl or a headless EGL/OpenGL 4.5 driver is missing."""


def create_context(backend="egl"):
    try:
        import moderngl
    except ImportError as e:
        raise PeerUnavailable(f"moderngl is not installed ({e}); `pip install 'epr[peer]'` "
                              "(or `pip install moderngl`)") from None
    try:
        return moderngl.create_context(standalone=True, backend=backend, require=450)
    except Exception as e:  # moderngl raises plain Exception when EGL/GL cannot be loaded
        raise PeerUnavailable(f"no headless OpenGL 4.5 context via {backend} ({type(e).__name__}: {e}); on "
                              "Debian/Ubuntu: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri") from None


def face_projection(face: int, near: float, far: float) -> np.ndarray:
    """4x4 clip matrix of one cube face: clip = (sc, tc, depth, ma) of a center-relative point."""
    a = GL_CUBE_AXES[face]
    p = np.zeros((4, 4))
    p[0, :3], p[1, :3], p[3, :3] = a[0], a[1], a[2]
    # z_ndc = -1 at ma = near, +1 at ma = far (standard perspective depth)
    p[2, :3] = a[2] * (far + near) / (far - near)
    p[2, 3] = -2.0 * far * near / (far - near)
    return p


def sphere_in_face(face: int, c_rel, r: float, near: float) -> bool:
    """Is a bounding sphere (center relative to the cube center) at least partly in the face frustum?"""
    sc, tc, ma = GL_CUBE_AXES[face] @ c_rel
    k = r * math.sqrt(2.0)  # the side planes |sc| = ma, |tc| = ma have unit normals (+-1, 0, 1)/sqrt2
    return ma + r >= near and ma - sc >= -k and ma + sc >= -k and ma - tc >= -k and ma + tc >= -k


def _mat4(m) -> bytes:
    return np.ascontiguousarray(np.asarray(m, np.float64).T, dtype=np.float32).tobytes()  # column-major


def _mat3(m) -> bytes:
    return np.ascontiguousarray(np.asarray(m, np.float64).T, dtype=np.float32).tobytes()


class GLCubePeer:
    """Cube maps of a set of objects with OpenGL 4.5 (moderngl, headless EGL).

    meshes: per object a dict with `vertices` (n,3) and `normals` (n,3) in object-local
    coordinates, `faces` (m,3) counter-clockwise seen from outside, `albedo` (3,), and `radius`,
    the bounding-sphere radius about the local origin in local units (scaled per frame by the
    model matrix's largest singular value).
    """

    def __init__(self, meshes, n_cubes: int, max_res: int, backend="egl", ctx=None):
        self.ctx = ctx or create_context(backend)
        ctx = self.ctx
        self.prog = ctx.program(vertex_shader=VERTEX_SHADER, fragment_shader=FRAGMENT_SHADER)
        self.u = {k: self.prog[k] for k in ("model_rel", "nmat", "proj", "albedo", "light_rel",
                                            "light_color", "ambient")}
        self.objects = []
        for m in meshes:
            v = np.asarray(m["vertices"], np.float32).reshape(-1, 3)
            n = np.asarray(m["normals"], np.float32).reshape(-1, 3)
            f = np.ascontiguousarray(np.asarray(m["faces"], np.uint32).reshape(-1, 3))
            vbo = ctx.buffer(np.hstack([v, n]).astype(np.float32).tobytes())
            ibo = ctx.buffer(f.tobytes())
            vao = ctx.vertex_array(self.prog, [(vbo, "3f 3f", "in_pos", "in_nrm")], ibo,
                                   index_element_size=4)
            self.objects.append({"vao": vao, "vbo": vbo, "ibo": ibo, "triangles": len(f),
                                 "albedo": np.asarray(m["albedo"], np.float64)[:3],
                                 "radius": float(m["radius"])})
        self.max_res = int(max_res)
        # one atlas per cube map (six face viewports side by side), one shared depth buffer
        self.depth = ctx.depth_renderbuffer((6 * self.max_res, self.max_res))
        self.atlases = []
        for _ in range(int(n_cubes)):
            dist = ctx.texture((6 * self.max_res, self.max_res), 1, dtype="f4")
            color = ctx.texture((6 * self.max_res, self.max_res), 4, dtype="f1")
            fbo = ctx.framebuffer(color_attachments=[dist, color], depth_attachment=self.depth)
            self.atlases.append({"dist": dist, "color": color, "fbo": fbo, "res": 0})
        self.queries = [ctx.query(time=True) for _ in range(int(n_cubes))]
        self.front = ["ccw" if np.linalg.det(GL_CUBE_AXES[f]) < 0 else "cw" for f in range(6)]

    @property
    def info(self) -> dict:
        i = self.ctx.info
        return {"renderer": i.get("GL_RENDERER"), "version": i.get("GL_VERSION"), "vendor": i.get("GL_VENDOR")}

    def render(self, models, cubes, light_pos, light_color, ambient) -> dict:
        """One frame's cube maps.

        models: (N,4,4) float64 model matrices (object-local -> world). cubes: per cube map a tuple
        (center (3,) world, object index left out, res; res 0 = none this frame). Returns timings
        per cube map (GL timer query and wall clock, ms) and culling counts.
        """
        ctx = self.ctx
        import moderngl
        ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.cull_face = "back"
        models = np.asarray(models, np.float64).reshape(-1, 4, 4)
        lin = models[:, :3, :3]
        nmats = np.linalg.inv(lin).transpose(0, 2, 1)
        centers = models[:, :3, 3]
        radii = np.array([o["radius"] for o in self.objects]) * np.linalg.norm(lin, ord=2, axis=(1, 2))
        light_pos = np.asarray(light_pos, np.float64)
        self.u["light_color"].value = tuple(float(x) for x in np.asarray(light_color)[:3])
        self.u["ambient"].value = float(ambient)
        wall_ms, drawn, culled, tris = [], 0, 0, 0
        for k, (c, skip, res) in enumerate(cubes):
            res = int(res)
            self.atlases[k]["res"] = res
            if res <= 0:
                wall_ms.append(0.0)
                continue
            if res > self.max_res:
                raise ValueError(f"cube map {k}: resolution {res} exceeds the peer's max {self.max_res}")
            c = np.asarray(c, np.float64)
            rel = centers - c
            others = [i for i in range(len(self.objects)) if i != skip]
            far = max([np.linalg.norm(rel[i]) + radii[i] for i in others] + [1e-6]) * 1.01
            near = far * NEAR_FRACTION
            # host work a user's frame does anyway: per-object matrices relative to the cube center
            mrel = models.copy()
            mrel[:, :3, 3] = rel
            ctx.finish()
            t0 = time.perf_counter()
            fbo = self.atlases[k]["fbo"]
            with self.queries[k]:
                fbo.use()
                fbo.clear(-1.0, -1.0, -1.0, -1.0, depth=1.0, viewport=(0, 0, 6 * res, res))
                self.u["light_rel"].value = tuple(float(x) for x in light_pos - c)
                for f in range(6):
                    ctx.viewport = (f * res, 0, res, res)
                    ctx.front_face = self.front[f]
                    self.u["proj"].write(_mat4(face_projection(f, near, far)))
                    for i in others:
                        if not sphere_in_face(f, rel[i], radii[i], near):
                            culled += 1
                            continue
                        o = self.objects[i]
                        self.u["model_rel"].write(_mat4(mrel[i]))
                        self.u["nmat"].write(_mat3(nmats[i]))
                        self.u["albedo"].value = tuple(float(x) for x in o["albedo"])
                        o["vao"].render(moderngl.TRIANGLES)
                        drawn += 1
                        tris += o["triangles"]
            ctx.finish()
            wall_ms.append((time.perf_counter() - t0) * 1e3)
        gl = [self.queries[k].elapsed / 1e6 if int(cubes[k][2]) > 0 else 0.0 for k in range(len(cubes))]
        return {"gl_ms": gl, "wall_ms": wall_ms, "draws": drawn, "culled_draws": culled,
                "triangles_submitted": tris}

    def read(self, k):
        """Cube map k as (distance (6,res,res) float32 with inf where empty, rgba (6,res,res,4) uint8)."""
        a = self.atlases[k]
        res = a["res"]
        if res <= 0:
            return np.zeros((6, 0, 0), np.float32), np.zeros((6, 0, 0, 4), np.uint8)
        vp = (0, 0, 6 * res, res)
        d = np.frombuffer(a["fbo"].read(viewport=vp, components=1, attachment=0, dtype="f4"), np.float32)
        col = np.frombuffer(a["fbo"].read(viewport=vp, components=4, attachment=1, dtype="f1"), np.uint8)
        # rows come bottom-up (window y = 0 first) = face row t = 0 first: already [t][s]
        d = d.reshape(res, 6, res).transpose(1, 0, 2).copy()
        col = col.reshape(res, 6, res, 4).transpose(1, 0, 2, 3).copy()
        empty = d < 0.0
        d[empty] = np.inf
        col[empty] = 0
        return d, col

    def release(self, context=True):
        for o in self.objects:
            for key in ("vao", "vbo", "ibo"):
                o[key].release()
        for a in self.atlases:
            for key in ("fbo", "dist", "color"):
                a[key].release()
        self.depth.release()
        self.prog.release()
        if context:
            self.ctx.release()
