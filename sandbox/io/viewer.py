"""Screenshots of a recording in the real rerun viewer, headless (recording side: imports rerun).

:func:`snapshot` spawns a fresh headless native viewer (``rerun`` from the
venv), opens the recording, moves the time cursor to ``at_s`` on the
``sim_time`` timeline, waits until the frame has been painted, and returns
the PNG bytes. It needs a Vulkan driver: on Debian,
``apt-get install -y mesa-vulkan-drivers libvulkan1`` (the software
rasterizer lavapipe is enough); :func:`vulkan_available` tells whether one is installed.
"""

from __future__ import annotations

import os
import shutil
import socket
import sys
import time
from pathlib import Path

__all__ = ["SnapshotError", "rerun_executable", "snapshot", "vulkan_available"]


class SnapshotError(RuntimeError):
    """The viewer could not be started or did not produce a picture."""


def rerun_executable() -> str | None:
    """The ``rerun`` binary that belongs to this Python's rerun-sdk (the venv's), else the one on PATH."""
    here = Path(sys.executable).parent / "rerun"
    if here.exists():
        return str(here)
    return shutil.which("rerun")


def vulkan_available() -> tuple[bool, str]:
    """Whether a Vulkan loader and an ICD (driver) are installed, with a reason when not."""
    import ctypes.util

    if ctypes.util.find_library("vulkan") is None:
        return False, "no Vulkan loader (libvulkan1): apt-get install -y mesa-vulkan-drivers libvulkan1"
    dirs = [Path("/usr/share/vulkan/icd.d"), Path("/etc/vulkan/icd.d"), Path("/usr/local/share/vulkan/icd.d")]
    icds = [p for d in dirs if d.is_dir() for p in d.glob("*.json")]
    if not icds and not os.environ.get("VK_ICD_FILENAMES") and not os.environ.get("VK_DRIVER_FILES"):
        return False, "no Vulkan driver (ICD): apt-get install -y mesa-vulkan-drivers"
    return True, ""


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


#: The viewer's start-up notifications fade after a few seconds: no picture is taken earlier.
NOTIFICATIONS_S = 6.0


def snapshot(path: str | Path, at_s: float | None = None, *, view: str | None = None, settle_s: float = 1.5,
             max_size: int | None = None, timeout_s: float = 60.0) -> bytes:
    """PNG bytes of the whole viewer (or of the view named ``view``) showing ``path`` at ``at_s`` seconds
    of simulated time (default: the end of the recording)."""
    from rerun.experimental import ViewerClient

    exe = rerun_executable()
    if exe is None:
        raise SnapshotError("the rerun viewer binary is not installed (it comes with rerun-sdk)")
    ok, why = vulkan_available()
    if not ok:
        raise SnapshotError(why)
    p = Path(path).resolve()
    started = time.monotonic()
    try:
        client = ViewerClient.spawn(headless=True, port=_free_port(), hide_welcome_screen=True,
                                    executable_path=exe, memory_limit="4GiB")
    except Exception as exc:  # the spawn helper raises plain exceptions
        raise SnapshotError(f"could not start a headless rerun viewer: {exc}") from None
    try:
        deadline = time.monotonic() + timeout_s
        client.open(str(p))
        state = client.get_state()
        while time.monotonic() < deadline:
            state = client.get_state()
            rec = next((r for r in state.recordings if r.timelines), None)
            if rec is not None and not state.loading:
                break
            time.sleep(0.2)
        else:
            raise SnapshotError(f"the viewer did not finish loading {p} in {timeout_s:g} s")
        sim = next((t for t in rec.timelines if t.name == "sim_time"), None)
        if sim is None:
            raise SnapshotError(f"{p}: no sim_time timeline (not a laneless recording?)")
        end_s = (sim.end or 0) / 1e9
        t = end_s if at_s is None else min(max(float(at_s), (sim.start or 0) / 1e9), end_s)
        client.set_time("sim_time", duration=t, play_state="paused", recording=rec.store_id)
        view_id = None
        if view is not None:
            names = {v.name: v.view_id for v in client.get_state().views}
            match = [vid for name, vid in names.items() if name == view or name.startswith(view)]
            if not match:
                raise SnapshotError(f"no view named {view!r} (views: {', '.join(sorted(names))})")
            view_id = match[0]
        # Let the frame settle and the start-up notifications fade, then take two shots and keep the later.
        time.sleep(max(settle_s, NOTIFICATIONS_S - (time.monotonic() - started)))
        client.take_screenshot(view_id, max_size=max_size)
        time.sleep(0.3)
        png = client.take_screenshot(view_id, max_size=max_size)
        if not png.startswith(b"\x89PNG"):
            raise SnapshotError("the viewer returned no PNG")
        return png
    finally:
        try:
            client.quit()
        except Exception:
            pass
