"""Is offscreen rendering possible here? A Vulkan loader, a Vulkan driver (a physical device) and
Taichi's GGUI must all be present. Checked without Taichi, through the Vulkan loader itself."""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os

INSTALL_HINT = ("to render, install Mesa's Vulkan (lavapipe, runs on the CPU) as root: "
                "apt-get update && apt-get install -y mesa-vulkan-drivers libvulkan1")


class RenderUnavailable(RuntimeError):
    """Rendering is impossible on this machine (no Vulkan loader, driver or GGUI); the message
    says in one line how to get it. Simulation and metrics do not need it."""


class _InstanceCreateInfo(ctypes.Structure):
    _fields_ = [
        ("sType", ctypes.c_int32),
        ("pNext", ctypes.c_void_p),
        ("flags", ctypes.c_uint32),
        ("pApplicationInfo", ctypes.c_void_p),
        ("enabledLayerCount", ctypes.c_uint32),
        ("ppEnabledLayerNames", ctypes.c_void_p),
        ("enabledExtensionCount", ctypes.c_uint32),
        ("ppEnabledExtensionNames", ctypes.c_void_p),
    ]


def _load_loader():
    names = ["libvulkan.so.1", "libvulkan.so"]
    found = ctypes.util.find_library("vulkan")
    if found:
        names.append(found)
    for name in names:
        try:
            return ctypes.CDLL(name)
        except OSError:
            continue
    return None


def _count_devices(lib) -> int:
    """Number of Vulkan physical devices the loader reports (-1: no instance could be made)."""
    create = lib.vkCreateInstance
    create.restype = ctypes.c_int32
    create.argtypes = [ctypes.POINTER(_InstanceCreateInfo), ctypes.c_void_p, ctypes.POINTER(ctypes.c_void_p)]
    enum = lib.vkEnumeratePhysicalDevices
    enum.restype = ctypes.c_int32
    enum.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32), ctypes.c_void_p]
    destroy = lib.vkDestroyInstance
    destroy.restype = None
    destroy.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    info = _InstanceCreateInfo(1, None, 0, None, 0, None, 0, None)  # VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO
    inst = ctypes.c_void_p()
    if create(ctypes.byref(info), None, ctypes.byref(inst)) != 0 or not inst.value:
        return -1
    try:
        count = ctypes.c_uint32(0)
        if enum(inst, ctypes.byref(count), None) not in (0, 5):  # VK_SUCCESS, VK_INCOMPLETE
            return 0
        return int(count.value)
    finally:
        destroy(inst, None)


@functools.lru_cache(maxsize=None)
def _probe(env_key) -> tuple[bool, str]:
    lib = _load_loader()
    if lib is None:
        return False, f"rendering disabled: no Vulkan loader (libvulkan.so.1); {INSTALL_HINT}"
    try:
        n = _count_devices(lib)
    except (AttributeError, OSError) as e:  # a broken loader
        return False, f"rendering disabled: the Vulkan loader does not work ({e}); {INSTALL_HINT}"
    if n < 0:
        return False, f"rendering disabled: Vulkan has no driver (vkCreateInstance failed); {INSTALL_HINT}"
    if n == 0:
        return False, f"rendering disabled: Vulkan reports no device; {INSTALL_HINT}"
    try:
        from taichi._lib import core as _ti_core

        if not getattr(_ti_core, "GGUI_AVAILABLE", True):
            return False, "rendering disabled: this Taichi build has no GGUI (reinstall taichi==1.7.4 from PyPI)"
    except ImportError as e:  # pragma: no cover - taichi is a dependency
        return False, f"rendering disabled: taichi is not importable ({e})"
    return True, f"Vulkan ready ({n} device{'s' if n != 1 else ''})"


def rendering_available() -> tuple[bool, str]:
    """(True, "Vulkan ready ...") or (False, a one-line message saying how to get rendering).

    Cached per Vulkan-related environment (VK_ICD_FILENAMES, VK_DRIVER_FILES)."""
    key = tuple(os.environ.get(k, "") for k in ("VK_ICD_FILENAMES", "VK_DRIVER_FILES", "LD_LIBRARY_PATH"))
    return _probe(key)
