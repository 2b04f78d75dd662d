"""epr: eye-resolution point rendering of dynamic cube-mapped reflections on OpenCL.

The Python API other programs use as a portable compute backend:

    scene = epr.load_scene("default")             # or a path to a TOML scene
    r = epr.Renderer(scene, technique="epr")     # "mvr", "vir" or "epr"
    frame = r.render(0)                          # .image, .cubemaps, .stats, .cube_centers
    distance, rgba = epr.decode(frame.cubemaps[0])
"""

from .config import RenderConfig
from .cubemap import cubemap_directions, decode, encode
from .errors import DeviceError, EprError, InputError, InputNotice
from . import export
from .build import SceneBuilder
from .handover import CubeSlot, DeviceCubemaps
from .inputs import Camera, FrameInput, Poses, look_at
from .renderer import Frame, Renderer
from . import points as _points  # noqa: F401  (registers VIR and EPR)
from . import raytrace as _raytrace  # noqa: F401  (registers the Embree references; embreex only when used)
from .scene import load_scene

__all__ = ["load_scene", "Renderer", "Frame", "RenderConfig", "decode", "encode", "cubemap_directions",
           "SceneBuilder", "Camera", "Poses", "FrameInput", "look_at", "DeviceCubemaps", "CubeSlot",
           "EprError", "InputError", "DeviceError", "InputNotice"]
__version__ = "0.1.0"
