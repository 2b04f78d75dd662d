"""The point techniques, VIR and EPR: one pass over the triangles per frame for all cube maps.

count (per triangle: spacing and lattice size) -> exclusive scan (pyopencl) -> emit points ->
splat into every reflector's cube map. VIR spaces points so that every texel of every cube map
gets one, each writing one texel; EPR spaces them as finely as the eye can resolve in a
reflection (never finer than VIR) and splats each over the texels its footprint covers.
"""

from __future__ import annotations

import numpy as np
import pyopencl as cl
from pyopencl.scan import ExclusiveScanKernel

from . import structs
from .device import Uploads, event_ms, span_ms
from .errors import InputError
from .lod import lod_report, sampling_groups
from .techniques import Technique, raster_cube_maps, register

MF = cl.mem_flags
F4 = (np.float32, 4)

POINTS_PARAMS = np.dtype([
    ("eye", F4), ("eye_angle", np.float32), ("density_scale", np.float32), ("n_triangles", np.uint32),
    ("n_reflectors", np.uint32), ("max_points", np.uint32), ("n_points", np.uint32), ("n_texels", np.uint32),
    ("first_triangle", np.uint32), ("first_point", np.uint32), ("mask_words", np.uint32), ("read_mask", np.uint32),
    ("pad2", np.uint32)])
POINT = np.dtype([("pos", F4), ("axis_u", F4), ("normal", F4), ("color", np.uint32), ("object", np.uint32),
                  ("triangle", np.uint32), ("entry", np.uint32)])
structs.register("points_params", POINTS_PARAMS)
structs.register("point_t", POINT)

# Most points one triangle is sampled with: a triangle whose lattice would need more (one near a
# cube map's center: VIR's spacing shrinks with the distance) is rasterized instead, into the maps
# its points would have served (counted in the stats as capped_triangles), never sampled coarser.
MAX_POINTS_PER_TRIANGLE = 1 << 20

_scans: dict = {}


def _scan_kernel(ctx):
    k = _scans.get(ctx)
    if k is None:
        import warnings
        with warnings.catch_warnings():
            # pyopencl's own scan kernels: a driver's build chatter about them (Intel's) is not ours to act on
            warnings.simplefilter("ignore", cl.CompilerWarning)
            k = _scans[ctx] = ExclusiveScanKernel(ctx, np.uint32, "a+b", neutral="0")
    return k


class PointTechnique(Technique):
    is_epr = False

    def __init__(self, device, plan, geometry):
        super().__init__(device, plan, geometry)
        n = max(len(geometry.tris_host), 1)  # a frame lists each (object, level) at most once
        ctx = device.ctx
        self.counts = cl.Buffer(ctx, MF.READ_WRITE, 4 * (n + 1))
        self.spacing = cl.Buffer(ctx, MF.READ_WRITE, 4 * n)
        self.counters = cl.Buffer(ctx, MF.READ_WRITE, 16)
        self.capped_list = cl.Buffer(ctx, MF.READ_WRITE, 4 * n)  # list entries over the cap (count_points)
        self._recount = None        # the fallback's later passes: count_points' outputs, thrown away
        self._upload = Uploads(device)
        self.refl = self.meta = None  # this frame's reflector tables (see _tables)
        self.points = None
        self.point_capacity = 0
        self.scan = _scan_kernel(ctx)
        self.n_sampled = 0          # this frame's triangles to sample (positions in tri_list)
        self.tri_list = None        # per listed triangle: device triangle index, sampling group
        self.group_masks = None     # per group: the reflector slots it serves
        self.mask_words = 1
        self.reach = None           # per listed triangle (count_points): the slots its points splat into
        self.reach_words = 0        # mask words the reach buffer holds
        self._reads_buf, self._reads_words = None, 0  # group_reads' output, and the words it holds
        self.group_objects = self.group_levels = None  # each group's object and level
        self._tri_key = None        # the choice the uploaded list holds
        self._radii = None          # (groups' objects and levels, their levels' radii)
        self._build_kernels()

    def _build_kernels(self):
        """Build every kernel the frames launch now, with the renderer's other programs: a build
        error surfaces at construction, and the first frame's time is a frame's."""
        plan = self.plan
        stages = [("generate_splat", p) for p in plan.passes] if plan.fused else \
            [(st, p) for p in plan.passes for st in ("count_points", "splat_points")] + [("emit_points", None)]
        if self.is_epr and plan.read_mask:
            stages.append(("group_reads", None))
        for stage, p in stages:
            self._kernel(stage, plan.options("points", p) if p is not None else plan.options("points"))

    def _triangle_list(self, layout):
        """This frame's triangles to sample, in sampling groups: each (object, level of detail)
        in use, with the cube maps it serves (with LOD per map an object may be sampled at a
        coarse level for far maps and a finer one for near maps; an object that can land in no
        map is not sampled)."""
        g, cfg = self.geometry, self.config
        choice = g.lod.choose(g.models, layout, cfg.lod_tolerance if cfg.lod else 0.0, per_map=self.plan.lod_per_map)
        self.lod_choice = choice
        key = (choice.shape, choice.tobytes())
        if self.tri_list is not None and key == self._tri_key:
            return
        objects, levels, masks = sampling_groups(choice)
        self.group_objects, self.group_levels = objects, levels
        ids, groups = g.lod.triangles(objects, levels)
        entries = np.zeros((max(len(ids), 1), 2), np.uint32)
        entries[:len(ids), 0] = ids
        entries[:len(ids), 1] = groups
        self.n_sampled, self.tri_ids = len(ids), ids
        self.tri_list = self._upload("tri_list", entries)
        self.mask_words = masks.shape[1]
        self.group_masks = self._upload("group_masks", masks if len(masks) else np.zeros((1, 1), np.uint32))
        words = max(len(self.geometry.tris_host), 1) * self.mask_words
        if words > self.reach_words:
            self.reach = cl.Buffer(self.device.ctx, MF.READ_WRITE, 4 * words)
            self.reach_words = words
        self._tri_key = key

    def _kernel(self, stage: str, options):
        """The plan's entry point for `stage` in the plan's point program."""
        return self.device.kernel(self.plan.point_program(), self.plan.point_kernel(stage), options)

    def _tables(self, layout):
        """Per reflector slot: center (relative to the frame origin) and radius; res, atlas
        offset and object."""
        n = len(layout.objects)
        refl = np.zeros((max(n, 1), 4), np.float32)
        meta = np.zeros((max(n, 1), 4), np.uint32)
        if n:
            refl[:n, :3] = layout.centers_rel
            refl[:n, 3] = layout.radii
            meta[:n, 0] = layout.res
            meta[:n, 1] = layout.offsets
            meta[:n, 2] = layout.objects
        self.refl, self.meta = self._upload("refl", refl), self._upload("meta", meta)

    def point_budget(self) -> int:
        """Points one chunk of the cloud may hold: the memory budget, else a quarter of the
        device's memory, never more than one allocation."""
        caps = self.device.caps
        budget = self.config.memory_budget or caps.global_mem_bytes // 4
        return max(1, min(budget, caps.max_alloc_bytes) // POINT.itemsize)

    def render(self, state, target):
        g = self.geometry
        dev, q = self.device, self.device.queue
        ls = self.plan.work_group
        layout = state.layout
        stats = {"points": 0, "level_shade_ms": 0.0, "pointgen_ms": 0.0, "splat_ms": 0.0, "texels_written": 0,
                 "texels_direct": 0, "capped_triangles": 0, "chunks": 0}
        if g.n_triangles == 0 or len(layout.active) == 0:
            return stats
        self._tables(layout)
        self._triangle_list(layout)
        n_tri = self.n_sampled
        stats["triangles_sampled"] = n_tri
        stats["level_vertices"], level_events = g.shade_levels(self.group_objects, self.group_levels)
        q.flush()  # the levels shade while the host makes the groups' spheres
        choice, scales = self.lod_choice, g.scales
        # the report needs nothing from the device: made while the device counts (HostWork)
        state.host_work.add(lambda: stats.__setitem__(
            "lod", lod_report(g.lod, choice, [o.name for o in g.scene.objects], scales, layout)))
        params = structs.make(POINTS_PARAMS, eye=state.eye_rel, eye_angle=state.eye_pixel_angle,
                              density_scale=self.config.density_scale, n_triangles=n_tri,
                              n_reflectors=len(layout.objects), max_points=MAX_POINTS_PER_TRIANGLE,
                              n_texels=target.n_texels, mask_words=self.mask_words,
                              read_mask=int(self.is_epr and state.read_sat is not None))
        none = dev.placeholder()
        self._read_sat = state.read_sat if state.read_sat is not None else none
        self._group_reads, self._group_spheres, self._group_ms = none, none, 0.0
        base = self.plan.options("points")
        if params["read_mask"] and len(self.group_objects):
            self._mark_group_reads(params, state, base)
        if self.plan.fused:
            stats = self._render_fused(params, state, target, stats)
            stats["level_shade_ms"] = event_ms(level_events)  # (done: the fused pass read its counters)
            return stats
        ev = [cl.enqueue_fill_buffer(q, self.counters, np.uint32(0), 0, 8),
              cl.enqueue_fill_buffer(q, self.counts, np.uint32(0), 0, 4 * (n_tri + 1))]
        # EPR's count writes the texels of the pairs it keeps from the points: in the fallback it
        # runs again in each later pass (its other outputs then thrown away)
        recount = self.is_epr and self.plan.direct_centers > 0
        counts = [self._kernel("count_points", self.plan.options("points", p)) for p in target.passes]
        if n_tri:
            ev.append(self._count(counts[0], params, target, self.counts, self.spacing, self.reach, self.counters))
        # exclusive scan over n+1 entries: the last one is the total
        offsets = _array(q, self.counts, n_tri + 1)
        # the scan is several kernels and reports no events: time it between two markers
        before = cl.enqueue_marker(q)
        self.scan(offsets, queue=q)
        after = cl.enqueue_marker(q)
        state.host_work.run(q)
        total = np.empty(1, np.uint32)
        cl.enqueue_copy(q, total, self.counts, src_offset=4 * n_tri)
        counted = np.empty(2, np.uint32)
        cl.enqueue_copy(q, counted, self.counters)
        gen_ms = event_ms(ev) + span_ms(before, after) + self._group_ms
        n_points = int(total[0])
        stats["capped_triangles"] = int(counted[0])
        capped = self._capped(int(counted[0]), state)
        stats["points"] = n_points
        stats["texels_direct"] = int(counted[1])
        chunks = self._chunks(n_points) if n_points else []
        if chunks:
            self._ensure_points(max(p1 - p0 for _, _, p0, p1 in chunks))
        emit = self._kernel("emit_points", base)
        splat_ms = 0.0
        cev = [cl.enqueue_fill_buffer(q, self.counters, np.uint32(0), 0, 8)]
        # pass by pass (the fallback's payload pass needs every distance of the first): the chunks
        # of one cloud, a budget's worth at a time (atom_min makes the order irrelevant); more than
        # one chunk is emitted again in each pass
        for i, p in enumerate(target.passes):
            if i and recount and n_tri:
                again = self._recount_buffers()
                # its counters from zero, as the first count's: counters[0] indexes capped_list
                zero = cl.enqueue_fill_buffer(q, again[3], np.uint32(0), 0, 8)
                gen_ms += event_ms([zero, self._count(counts[i], params, target, *again)])
            splat = self._kernel("splat_points", self.plan.options("points", p))
            for t0, t1, p0, p1 in chunks:
                params["first_triangle"], params["n_triangles"], params["first_point"] = t0, t1, p0
                params["n_points"] = p1 - p0
                if i == 0 or len(chunks) > 1:
                    gen_ms += event_ms([dev.launch(emit, t1 - t0, p=params, tri_list=self.tri_list, pos=g.pos,
                                                   color=g.color, tris=g.tris, offsets=self.counts,
                                                   spacing=self.spacing, points=self.points, local_size=ls)])
                items = self.plan.splat_items(p1 - p0)
                splat_ms += event_ms([dev.launch(splat, items, p=params, points=self.points, pos=g.pos, tris=g.tris,
                                                 refl=self.refl, meta=self.meta, reach=self.reach,
                                                 atlas=target.draw_buffer, texels_written=self.counters,
                                                 read_sat=self._read_sat, local_size=ls)])
            stats["raster_ms"] = stats.get("raster_ms", 0.0) + self._raster_capped(capped, state, target, p)
            params["first_triangle"], params["n_triangles"], params["first_point"] = 0, n_tri, 0
        written = np.zeros(2, np.uint32)
        if chunks:  # no splat, no write to count (the counters were just cleared): no wait here
            cl.enqueue_copy(q, written, self.counters)
        stats["level_shade_ms"] = event_ms(level_events)  # (done: the queue is in order)
        stats.update(pointgen_ms=gen_ms, splat_ms=splat_ms + event_ms(cev), chunks=len(chunks),
                     # in the fallback every texel write happens in both passes: report one frame's
                     texels_written=int(written[0]) // len(target.passes) + int(counted[1]))
        return stats

    def _count(self, kernel, params, target, counts, spacing, reach, counters):
        capped_list = self.capped_list if counters is self.counters else self._recount[5]
        return self.device.launch(kernel, self.n_sampled, counts=counts, spacing=spacing, reach=reach,
                                  counters=counters, capped_list=capped_list, **self._sampling_args(params, target),
                                  local_size=self.plan.work_group)

    def _sampling_args(self, params, target) -> dict:
        """The inputs count_points and generate_splat share: the frame's list of triangles to
        sample and its tables, the atlas its direct texels go to, the read mask's tables."""
        g = self.geometry
        return dict(p=params, tri_list=self.tri_list, pos=g.pos, color=g.color, tris=g.tris, refl=self.refl,
                    meta=self.meta, group_masks=self.group_masks, atlas=target.draw_buffer, read_sat=self._read_sat,
                    group_reads=self._group_reads, group_spheres=self._group_spheres)

    def _recount_buffers(self):
        """Scratch outputs for count_points' runs in the fallback's later passes (only its texel
        writes matter there)."""
        n = max(len(self.geometry.tris_host), 1)
        if self._recount is None or self._recount[0] < self.reach_words:
            ctx = self.device.ctx
            self._recount = (self.reach_words, cl.Buffer(ctx, MF.READ_WRITE, 4 * (n + 1)),
                             cl.Buffer(ctx, MF.READ_WRITE, 4 * n), cl.Buffer(ctx, MF.READ_WRITE, 4 * self.reach_words),
                             cl.Buffer(ctx, MF.READ_WRITE, 16), cl.Buffer(ctx, MF.READ_WRITE, 4 * n))
        return self._recount[1:5]

    def _render_fused(self, params, state, target, stats):
        """One kernel per texel pass makes every point and splats it at once: no cloud in memory,
        so no budget to split it by. Its time is all splat_ms (pointgen_ms stays 0)."""
        dev, q = self.device, self.device.queue
        written = np.zeros(4, np.uint32)
        splat_ms = 0.0
        for p in target.passes:
            ev = [cl.enqueue_fill_buffer(q, self.counters, np.uint32(0), 0, 16)]
            if self.n_sampled:
                k = self._kernel("generate_splat", self.plan.options("points", p))
                ev.append(dev.launch(k, self.n_sampled, reach=self.reach, counters=self.counters,
                                     capped_list=self.capped_list, **self._sampling_args(params, target),
                                     local_size=self.plan.work_group))
            state.host_work.run(q)
            cl.enqueue_copy(q, written, self.counters)
            splat_ms += event_ms(ev)
            stats["raster_ms"] = stats.get("raster_ms", 0.0) + self._raster_capped(
                self._capped(int(written[0]), state), state, target, p)
        splat_ms += self._group_ms
        stats.update(points=int(written[1]), capped_triangles=int(written[0]),
                     texels_written=int(written[2]) + int(written[3]), texels_direct=int(written[3]),
                     splat_ms=splat_ms, chunks=1 if written[1] else 0)
        return stats

    def _mark_group_reads(self, params, state, options):
        """Per sampling group, its bounding sphere (relative to the frame origin; the level's own
        radius, widened for float32 rounding) and the cube maps whose read masks it touches
        (`group_reads`), for count_points to take the others last."""
        g = self.geometry
        objs, levels = self.group_objects, self.group_levels
        centers = g.models[objs, :3, 3] - np.asarray(state.origin, np.float64)
        key = (objs.tobytes(), levels.tobytes(), g.lod.generation)
        if self._radii is None or self._radii[0] != key:
            self._radii = (key, np.array([g.lod.level_radius[o][v] for o, v in zip(objs, levels)]))
        radii = self._radii[1] * g.scales[objs]
        spheres = np.zeros((len(objs), 4), np.float32)
        spheres[:, :3] = centers
        spheres[:, 3] = radii * (1 + 1e-5) + 1e-5 * (np.linalg.norm(centers, axis=1) + radii)
        self._group_spheres = self._upload("group_spheres", spheres)
        n = len(objs) * self.mask_words
        if self._reads_words < n:
            self._reads_buf, self._reads_words = cl.Buffer(self.device.ctx, MF.READ_WRITE, 4 * n), n
        q = self.device.queue
        ev = [cl.enqueue_fill_buffer(q, self._reads_buf, np.uint32(0), 0, 4 * n)]
        k = self._kernel("group_reads", options)
        ev.append(self.device.launch(k, (len(objs), int(params["n_reflectors"])), p=params,
                                     spheres=self._group_spheres, refl=self.refl, meta=self.meta,
                                     read_sat=self._read_sat, reads=self._reads_buf, n_groups=np.uint32(len(objs)),
                                     local_size=self.plan.work_group))
        self._group_reads = self._reads_buf
        self._group_ms = event_ms(ev)

    def _capped(self, n_capped, state):
        """This frame's triangles over the cap: (their triangles as uint4 rows, each with the
        slots its reach mask leaves it, or None)."""
        if not n_capped:
            return None
        q = self.device.queue
        entries = np.empty(n_capped, np.uint32)
        cl.enqueue_copy(q, entries, self.capped_list)
        entries.sort()  # atomic order varies; the draw does not depend on it, the upload's bytes need not
        reach = np.empty(self.n_sampled * self.mask_words, np.uint32)
        cl.enqueue_copy(q, reach, self.reach)
        reach = reach.reshape(self.n_sampled, self.mask_words)[entries]
        tris = self.geometry.tris_host[self.tri_ids[entries]]
        return tris, reach

    def _raster_capped(self, capped, state, target, p) -> float:
        """Rasterize the triangles over the cap (pass p) into each map their reach masks leave them."""
        if capped is None:
            return 0.0
        tris, reach = capped
        layout = state.layout
        ms = 0.0
        for k in layout.active:
            rows = np.nonzero((reach[:, k >> 5] >> np.uint32(k & 31)) & np.uint32(1))[0]
            if not len(rows):
                continue
            buf = self._upload("capped_tris", np.ascontiguousarray(tris[rows]))
            # never culled: the bound is infinite (the view cull is for whole meshes' groups)
            items = np.zeros(((len(rows) + 7) // 8, 4), np.float32)
            items[:, 3] = np.inf
            ms += raster_cube_maps(self, state, target, [k], buf, len(rows), self._upload("capped_items", items),
                                   passes=[p], all_vertices=True)
        return ms

    def _chunks(self, n_points):
        """[(first triangle, end triangle, first point, end point)] within the point budget."""
        n = self.n_sampled
        budget = self.point_budget()
        if n_points <= budget:
            return [(0, n, 0, n_points)]
        offsets = np.empty(n + 1, np.uint32)
        cl.enqueue_copy(self.device.queue, offsets, self.counts)
        offsets = offsets.astype(np.int64)
        chunks, t0 = [], 0
        while t0 < n:
            t1 = int(np.searchsorted(offsets, offsets[t0] + budget, side="right")) - 1
            t1 = min(t1, n)
            if t1 <= t0:
                need = int(offsets[t0 + 1] - offsets[t0]) * POINT.itemsize
                raise InputError("--memory-budget", f"{budget * POINT.itemsize} bytes cannot hold the {need} bytes "
                                 f"of points of triangle {int(self.tri_ids[t0])}; raise it to at least {need} bytes")
            chunks.append((t0, t1, int(offsets[t0]), int(offsets[t1])))
            t0 = t1
        return chunks

    def _ensure_points(self, n):
        if n <= self.point_capacity:
            return
        cap = min(int(n * 1.25) + 1024, self.point_budget())  # headroom: animation rarely reallocates
        cap = max(cap, n)
        self.points = cl.Buffer(self.device.ctx, MF.READ_WRITE, cap * POINT.itemsize)
        self.point_capacity = cap

    def _need_cloud(self):
        if self.plan.fused:
            raise InputError("fused", "with fused=True the point cloud is never stored; render with fused=False "
                                      "to read it")

    def read_points(self, n) -> np.ndarray:
        self._need_cloud()
        out = np.empty(n, POINT)
        if n:
            cl.enqueue_copy(self.device.queue, out, self.points)
        return out

    def read_capped(self, n) -> np.ndarray:
        """The tri_list entries of this frame's n triangles over the cap (stats["capped_triangles"]), sorted."""
        entries = np.empty(n, np.uint32)
        if n:
            cl.enqueue_copy(self.device.queue, entries, self.capped_list)
        return np.sort(entries)

    def read_counts(self) -> tuple[np.ndarray, np.ndarray]:
        """Offsets and spacings of this frame's sampled triangles, in tri_list order."""
        self._need_cloud()
        n = self.n_sampled
        offs = np.empty(n + 1, np.uint32)
        sp = np.empty(n, np.float32)
        cl.enqueue_copy(self.device.queue, offs, self.counts)
        cl.enqueue_copy(self.device.queue, sp, self.spacing)
        return offs, sp


def _array(queue, buf, n):
    import pyopencl.array as cla
    return cla.Array(queue, (n,), np.uint32, data=buf)


@register
class VIR(PointTechnique):
    """View-independent rasterization: points dense enough for every texel of every cube map."""

    name = "vir"
    is_epr = False


@register
class EPR(PointTechnique):
    """Eye-resolution point rendering: points as dense as the eye resolves in reflections."""

    name = "epr"
    is_epr = True
