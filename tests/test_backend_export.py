"""Cube maps handed over on the device, and written as KTX2 and OpenEXR; sequences as video.

The KTX2 files are parsed here field by field from the KTX 2.0 specification (a reader written
for the test, not the writer's code run backwards); with Khronos' pyktx importable, they are read
back with it too. The OpenEXR cube's orientation is checked against a port of OpenEXR's own
`Imf::CubeMap::direction` (ImfEnvmap.cpp): every texel of every face must hold the texel the GL
cube map holds in that direction.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

import epr
from epr import export
from epr.cubemap import EMPTY, cubemap_directions, lookup

SIZE = (64, 48)
NO_LOOKUP = 0xFFFFFFFF  # a pixel that reads no cube map (cube_lookups)


@pytest.fixture(scope="module")
def scene():
    return epr.load_scene("default", camera={"resolution": list(SIZE)})


@pytest.fixture(scope="module")
def frame(device, scene):
    return epr.Renderer(scene, "mvr", 16, device=device).render(3)


# ---- handed over on the device ---------------------------------------------------------------

def test_device_cubemaps_are_the_atlas_without_a_copy(device, scene):
    r = epr.Renderer(scene, "epr", 16, device=device, adaptive=True, min_cube_res=8, max_cube_res=32)
    f = r.render(3)  # read back too: the reference
    d = f.device_cubemaps
    assert d.words.data.int_ptr == r.atlas.words.int_ptr  # the renderer's own buffer
    assert d.words.dtype == np.uint64 and d.words.shape == (f.stats["texels"],)
    assert [s.res for s in d.slots] == f.stats["cube_res"]
    assert [s.object for s in d.slots] == scene.reflectors
    offset = 0
    for k, s in enumerate(d.slots):
        assert s.offset == offset and s.name == scene.objects[s.object].name
        offset += 6 * s.res * s.res
        np.testing.assert_array_equal(d.read(k), f.cubemaps[k])
        np.testing.assert_array_equal(d.map(k).get(), f.cubemaps[k])
        np.testing.assert_array_equal(s.center, f.cube_centers[k])
    # a caller-driven frame reads nothing back unless asked; whole maps on request are the same
    cam, poses = scene.frame_input(3)
    g = r.render(camera=cam, poses=poses, whole_cubemaps=True)
    assert g.cubemaps == [] and g.eye_words is None
    for k in range(len(g.device_cubemaps.slots)):
        np.testing.assert_array_equal(g.device_cubemaps.read(k), f.cubemaps[k])
    # the next frame draws into the same buffer: the old handles refuse to read
    assert g.device_cubemaps.valid and not d.valid
    with pytest.raises(epr.InputError, match="overwritten"):
        d.read(0)
    with pytest.raises(epr.InputError, match="slot"):
        g.device_cubemaps.read(len(scene.reflectors))


def test_read_mask_frames_hand_over_partial_maps(device, scene):
    """EPR's read mask (a caller frame's default) draws only what the image needs: the image is the
    same bits, so is every texel a pixel reads, and no texel holds a nearer word than the whole
    map's (the mask only drops writes). A texel no pixel reads may keep a farther surface: a point
    whose footprint window holds a read texel writes the whole window, while a nearer triangle
    whose box holds none was dropped (a GPU's plan, direct_centers=64, shows it here)."""
    r = epr.Renderer(scene, "epr", 32, device=device)
    cam, poses = scene.frame_input(2)
    whole = r.render(camera=cam, poses=poses, read_cubemaps=True)
    part = r.render(camera=cam, poses=poses)
    np.testing.assert_array_equal(whole.image.view(np.uint32), part.image.view(np.uint32))
    looks = r.eye.read_lookups().reshape(-1)
    read = np.unique(looks[looks != NO_LOOKUP]).astype(np.int64)
    for k, slot in enumerate(part.device_cubemaps.slots):
        p, w = part.device_cubemaps.read(k).reshape(-1), whole.cubemaps[k].reshape(-1)
        drawn = p != EMPTY
        assert 0 < drawn.sum() < drawn.size
        mine = read[(read >= slot.offset) & (read < slot.offset + slot.n_texels)] - slot.offset
        assert len(mine) > 0
        np.testing.assert_array_equal(p[mine], w[mine])
        assert np.all(p >= w)  # empty (all ones) or the same or a farther word


# ---- KTX2, parsed from the specification ------------------------------------------------------

def _parse_ktx2(data: bytes) -> dict:
    """A KTX 2.0 reader for uncompressed, single-level files, written from the specification."""
    assert data[:12] == bytes([0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A])
    (vk_format, type_size, width, height, depth, layers, faces, levels, scheme) = struct.unpack_from("<9I", data, 12)
    dfd_off, dfd_len, kvd_off, kvd_len, sgd_off, sgd_len = struct.unpack_from("<4I2Q", data, 48)
    out = dict(vk_format=vk_format, type_size=type_size, width=width, height=height, depth=depth,
               layers=layers, faces=faces, levels=levels, scheme=scheme, sgd=(sgd_off, sgd_len))
    out["level_index"] = [struct.unpack_from("<3Q", data, 80 + 24 * i) for i in range(max(1, levels))]
    # Data Format Descriptor: total size, then the basic block
    total = struct.unpack_from("<I", data, dfd_off)[0]
    assert total == dfd_len == kvd_off - dfd_off  # the spec's validity rule
    w = struct.unpack_from(f"<{(total - 4) // 4}I", data, dfd_off + 4)
    out["dfd"] = dict(vendor=w[0] & 0x1FFFF, type=w[0] >> 17, version=w[1] & 0xFFFF, block_size=w[1] >> 16,
                      model=w[2] & 0xFF, primaries=(w[2] >> 8) & 0xFF, transfer=(w[2] >> 16) & 0xFF,
                      flags=w[2] >> 24, block_dims=[(w[3] >> (8 * i)) & 0xFF for i in range(4)],
                      bytes_plane=[(w[4 + i // 4] >> (8 * (i % 4))) & 0xFF for i in range(8)])
    samples = []
    for s in range((out["dfd"]["block_size"] - 24) // 16):
        a, pos, lower, upper = w[6 + 4 * s: 10 + 4 * s]
        samples.append(dict(bit_offset=a & 0xFFFF, bit_length=((a >> 16) & 0xFF) + 1, channel=(a >> 24) & 0xF,
                            qualifiers=(a >> 24) & 0xF0, position=pos, lower=lower, upper=upper))
    out["samples"] = samples
    # key/value data: length, key NUL value, padding to 4
    kv, p = {}, kvd_off
    while p < kvd_off + kvd_len:
        n = struct.unpack_from("<I", data, p)[0]
        key, _, value = data[p + 4:p + 4 + n].partition(b"\0")
        kv[key.decode()] = value
        p += 4 + n + (-n % 4)
    assert p == kvd_off + kvd_len
    out["kv"] = kv
    out["kv_order"] = list(kv)
    return out


def _level_faces(data, info, dtype, per_texel):
    off, length, ulength = info["level_index"][0]
    res = info["width"]
    return np.frombuffer(data, dtype, count=length // np.dtype(dtype).itemsize, offset=off).reshape(
        (6, res, res) + ((per_texel,) if per_texel > 1 else ())), (off, length, ulength)


def test_ktx2_cube_maps_follow_the_specification(frame, tmp_path):
    words = frame.cubemaps[0]
    res = words.shape[-1]
    dist, rgba = epr.decode(words)
    color_path, dist_path = export.write_cubemap_ktx2(tmp_path / "m", words)
    for path, vk, type_size, texel in ((color_path, 37, 1, 4), (dist_path, 100, 4, 4)):
        data = open(path, "rb").read()
        info = _parse_ktx2(data)
        assert (info["vk_format"], info["type_size"]) == (vk, type_size)
        assert (info["width"], info["height"], info["depth"], info["layers"], info["faces"]) == (res, res, 0, 0, 6)
        assert (info["levels"], info["scheme"], info["sgd"]) == (1, 0, (0, 0))
        d = info["dfd"]
        assert (d["vendor"], d["type"], d["version"], d["model"], d["primaries"], d["transfer"], d["flags"]) == \
            (0, 0, 2, 1, 1, 1, 0)  # RGBSDA, BT709, linear, straight alpha
        assert d["block_dims"] == [0, 0, 0, 0] and d["bytes_plane"] == [texel, 0, 0, 0, 0, 0, 0, 0]
        assert info["kv"]["KTXorientation"] == b"rd\0" and info["kv"]["KTXwriter"].startswith(b"epr")
        assert info["kv_order"] == sorted(info["kv_order"])
        off, length, ulength = info["level_index"][0]
        assert off % 4 == 0 and length == ulength == 6 * res * res * texel and off + length == len(data)
    # colour: R, G, B, A bytes in that order; alpha 0 exactly where empty
    cinfo = _parse_ktx2(open(color_path, "rb").read())
    assert [(s["channel"], s["bit_offset"], s["bit_length"], s["qualifiers"], s["lower"], s["upper"])
            for s in cinfo["samples"]] == [(0, 0, 8, 0, 0, 255), (1, 8, 8, 0, 0, 255), (2, 16, 8, 0, 0, 255),
                                           (15, 24, 8, 0, 0, 255)]
    got, _ = _level_faces(open(color_path, "rb").read(), cinfo, np.uint8, 4)
    empty = words == EMPTY
    np.testing.assert_array_equal(got[..., :3], rgba[..., :3])
    np.testing.assert_array_equal(got[..., 3], np.where(empty, 0, 255))
    # distance: one signed float sample, its bounds the bit patterns of -1.0 and 1.0
    dinfo = _parse_ktx2(open(dist_path, "rb").read())
    assert [(s["channel"], s["bit_length"], s["qualifiers"], s["lower"], s["upper"]) for s in dinfo["samples"]] == \
        [(0, 32, 0xC0, 0xBF800000, 0x3F800000)]
    got, _ = _level_faces(open(dist_path, "rb").read(), dinfo, "<f4", 1)
    np.testing.assert_array_equal(got, dist)  # bits of every distance, +inf where empty
    assert np.isfinite(got).mean() > 0.5


def test_ktx2_reads_back_with_pyktx(frame, tmp_path):
    ktx = pytest.importorskip("pyktx")
    color_path, dist_path = export.write_cubemap_ktx2(tmp_path / "m", frame.cubemaps[0])
    dist, rgba = epr.decode(frame.cubemaps[0])
    for path, want in ((color_path, rgba[..., :3]), (dist_path, dist)):
        tex = ktx.KtxTexture2.create_from_named_file(str(path), ktx.KtxTextureCreateFlagBits.LOAD_IMAGE_DATA_BIT)
        assert tex.num_faces == 6 and tex.base_width == want.shape[1]
        for face in range(6):
            raw = np.frombuffer(bytes(tex.image(0, 0, face)), np.uint8 if want.dtype == np.uint8 else "<f4")
            got = raw.reshape(want.shape[1], want.shape[2], -1)
            np.testing.assert_array_equal(got[..., :3] if want.ndim == 4 else got[..., 0], want[face])


def test_ktx2_rejects_bad_faces():
    with pytest.raises(epr.InputError, match=r"expected shape \(6, res, res, 4\)"):
        export.ktx2_cubemap(np.zeros((6, 4, 5, 4), np.uint8), "rgba8")
    with pytest.raises(epr.InputError, match="expected one of rgba8, r32f"):
        export.ktx2_cubemap(np.zeros((6, 4, 4)), "bc7")
    with pytest.raises(epr.InputError, match="packed texels"):
        export.write_cubemap_ktx2("/tmp/never", np.zeros((6, 4, 4), np.float32))


# ---- OpenEXR cube-face environment maps ------------------------------------------------------

def _exr_directions(res):
    """(6, res, res, 3): OpenEXR's Imf::CubeMap::direction for each face pixel (x column, y row
    of the face's block), with positions at texel centers ((i + 0.5) / res, not OpenEXR's
    (i / (res - 1)): epr's texel centers are GL's)."""
    c = (np.arange(res) + 0.5) / res * 2.0 - 1.0
    out = np.empty((6, res, res, 3))
    for face in range(6):
        for y in range(res):
            for x in range(res):
                # pixelPosition's inverse per face: (x, y) in the block -> positionInFace (px, py)
                if face == 0:
                    px, py = res - 1 - y, x
                elif face == 1:
                    px, py = res - 1 - y, res - 1 - x
                elif face == 3:
                    px, py = x, y
                elif face == 4:
                    px, py = res - 1 - x, res - 1 - y
                else:  # +Y, -Z
                    px, py = x, res - 1 - y
                a, b = c[px], c[py]
                out[face, y, x] = [(1, a, b), (-1, a, b), (a, 1, b), (a, -1, b), (a, b, 1), (a, b, -1)][face]
    return out


def test_exr_cube_face_map_matches_openexr_orientation(frame, tmp_path):
    import OpenImageIO as oiio

    words = frame.cubemaps[1]
    res = words.shape[-1]
    path = export.write_cubemap_exr(tmp_path / "m.exr", words)
    inp = oiio.ImageInput.open(str(path))
    spec = inp.spec()
    px = inp.read_image("float")
    inp.close()
    assert (spec.width, spec.height) == (res, 6 * res)
    assert tuple(spec.channelnames) == ("R", "G", "B", "A", "distance")
    assert spec.getattribute("textureformat") == "CubeFace Environment"
    faces = np.asarray(px).reshape(6, res, res, 5)
    want = lookup(words, _exr_directions(res))  # the GL map's texel in each pixel's direction
    dist, rgba = epr.decode(want)
    np.testing.assert_array_equal(faces[..., 4], dist)
    np.testing.assert_array_equal(faces[..., :3], rgba[..., :3].astype(np.float32) / np.float32(255.0))
    np.testing.assert_array_equal(faces[..., 3], np.where(want == EMPTY, 0.0, 1.0))
    # not vacuous: OpenEXR's layout is not GL's (a writer that kept GL's faces fails above)
    assert not np.array_equal(faces[..., 4], epr.decode(words)[0])


def test_cubemap_directions_agree_with_the_exr_port():
    """The port's face formulas, on directions alone: each pixel's direction lies in its face's
    major axis, as OpenEXR's faceAndPixelPosition selects it."""
    d = _exr_directions(4)
    major = np.argmax(np.abs(d), axis=-1)
    sign = np.take_along_axis(d, major[..., None], -1)[..., 0] > 0
    face = 2 * major + (~sign)
    np.testing.assert_array_equal(face, np.arange(6)[:, None, None].repeat(4, 1).repeat(4, 2))
    assert cubemap_directions(4).shape == d.shape


def test_export_cubemaps_of_a_caller_frame(device, scene, tmp_path):
    """A frame not read back is exported from its device buffers (read now)."""
    r = epr.Renderer(scene, "mvr", 16, device=device)
    cam, poses = scene.frame_input(0)
    f = r.render(camera=cam, poses=poses)
    assert f.cubemaps == []
    paths = export.export_cubemaps(f, tmp_path / "cubes", formats=("ktx2", "exr", "cross"))
    names = sorted(p.split("/")[-1] for p in paths)
    k0 = scene.objects[scene.reflectors[0]].name
    assert f"cube_0000_0_{k0}_color.ktx2" in names and f"cube_0000_0_{k0}.exr" in names
    assert len(paths) == 4 * len(scene.reflectors)
    with pytest.raises(epr.InputError, match="ktx2, exr, cross"):
        export.export_cubemaps(f, tmp_path, formats=("dds",))


# ---- video -------------------------------------------------------------------------------------

def _probe(path):
    import av

    with av.open(str(path)) as c:
        frames = list(c.decode(c.streams.video[0]))
    return len(frames), frames[0].width, frames[0].height, frames


@pytest.mark.parametrize("size", [(64, 48), (33, 25)], ids=["even", "odd"])
def test_video_frame_count_and_size(tmp_path, size):
    pytest.importorskip("av")
    w, h = size
    path = tmp_path / "a.mp4"
    with export.VideoWriter(path, fps=12) as v:
        for i in range(7):
            img = np.zeros((h, w, 3), np.float32)
            img[:, : (i + 1) * w // 8] = 0.8  # a bar that grows frame by frame
            v.write(img)
    n, fw, fh, frames = _probe(path)
    assert n == 7 and (fw, fh) == (w + w % 2, h + h % 2)
    first, last = frames[0].to_ndarray(format="rgb24"), frames[-1].to_ndarray(format="rgb24")
    assert last[:, :w].mean() > first[:, :w].mean() + 50  # the frames are the ones written, in order
    assert not list(tmp_path.glob(".*tmp*"))


def test_video_errors(tmp_path):
    pytest.importorskip("av")
    v = export.VideoWriter(tmp_path / "b.mp4")
    v.write(np.zeros((8, 8, 3), np.float32))
    with pytest.raises(epr.InputError, match="size of the first, 8x8"):
        v.write(np.zeros((10, 8, 3), np.float32))
    v.abort()
    assert not (tmp_path / "b.mp4").exists() and not list(tmp_path.iterdir())
    with pytest.raises(epr.InputError, match="no frames"):
        export.VideoWriter(tmp_path / "c.mp4").close()
    assert not list(tmp_path.iterdir())
    with pytest.raises(epr.InputError, match="video file name"):
        export.VideoWriter(tmp_path / "c.gif")
