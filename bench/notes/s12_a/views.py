"""The two views the s12_a scripts measure (bench/epr_bench/table.py's): the close-up at 1024x576
and Table 1's camera at 512x288, breakfast with 20 reflectors of the given size."""
import os
import sys

sys.path.insert(0, os.path.join(os.environ.get("WT", "/work/wt-a"), "bench"))
os.environ.setdefault("EPR_TUNING", "off")

from epr_bench.table import CLOSEUP_CAMERA, scene_of  # noqa: E402


def view_scene(view, size):
    """(scene, eye resolution) of `view` ("closeup" or "table1") at reflector size `size`."""
    res = (1024, 576) if view == "closeup" else (512, 288)
    return scene_of(20, size, res, 10, CLOSEUP_CAMERA if view == "closeup" else {}), res
