"""The device layer: choosing a device, reporting capabilities, building programs once, and
failures that name the kernel, the device and the problem."""

import numpy as np
import pytest

import epr
import epr.device
from epr.device import capabilities, list_devices, open_device


def test_capabilities_reported(device):
    caps = device.caps
    assert caps.name and caps.platform
    assert caps.global_mem_bytes > 0 and 0 < caps.max_alloc_bytes <= caps.global_mem_bytes
    assert isinstance(caps.int64_atomics, bool)
    assert caps.name in caps.describe()
    assert any(capabilities(d) == caps for _, d in list_devices())


def test_unknown_device_spec_lists_the_devices():
    with pytest.raises(epr.InputError) as e:
        open_device("no-such-device-xyz")
    msg = str(e.value)
    assert "no-such-device-xyz" in msg and "available" in msg


def test_pyopencl_ctx_is_honoured(monkeypatch):
    spec, dev = list_devices()[0]
    monkeypatch.setenv("PYOPENCL_CTX", spec)
    assert open_device().device == dev
    monkeypatch.setenv("PYOPENCL_CTX", "99:99")
    with pytest.raises(epr.InputError) as e:
        open_device()
    assert "PYOPENCL_CTX" in str(e.value)


# the device under test (--epr-device), not the automatic choice: these run on every implementation

def test_build_error_names_the_file_and_device_and_keeps_the_log(device):
    d = device
    with pytest.raises(epr.DeviceError) as e:
        d.program("shade.cl", ("-DEPR_ATOMICS64=1+",))  # `#if 1+` is a preprocessor error
    msg = str(e.value)
    assert "kernels/shade.cl" in msg and d.caps.name in msg and "-DEPR_ATOMICS64=1+" in msg
    assert "error" in msg.lower()  # the compiler's own log is part of the message


def test_second_build_is_a_cache_hit(device_spec):
    d = open_device(device_spec)  # a fresh Device: its counter starts at the first build
    d.program("shade.cl")
    n = d.builds
    d.program("shade.cl")
    d.kernel("shade.cl", "transform_shade")
    assert d.builds == n


def test_launch_failure_names_the_kernel_device_and_status(device):
    import pyopencl as cl
    d = device
    k = d.kernel("cubemap.cl", "resolve_planes")
    buf = cl.Buffer(d.ctx, cl.mem_flags.READ_WRITE, 64)
    too_big = d.caps.max_work_group_size * 2  # more work items per group than the device allows
    with pytest.raises(epr.DeviceError) as e:
        d.launch(k, too_big, buf, buf, np.uint32(1), local_size=too_big)
    msg = str(e.value)
    assert "resolve_planes" in msg and d.caps.name in msg and "WORK_GROUP_SIZE" in msg


# ---- the suite's own device selection (tests/conftest.py) ---------------------------------------


def test_a_test_without_the_device_fixture_gets_the_device_under_test(pytestconfig):
    """`epr.Renderer(scene)`, the command line and the bench open epr's automatic choice: under
    `--epr-device` that is the device under test, not PoCL (before, a run on Intel's runtime left
    every such test on PoCL)."""
    from conftest import _device_specs
    want = open_device(_device_specs(pytestconfig)[0]).caps
    assert epr.device.default_device().caps == want


def test_a_test_on_device_spec_alone_is_a_device_test(device_spec, request):
    """A test that opens its own fresh Device on the spec (no `device` fixture) is selected by
    `-m opencl` too (before, CI's device runs skipped it)."""
    assert request.node.get_closest_marker("opencl") is not None
