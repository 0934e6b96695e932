"""Screenshots of a recording in the real rerun viewer, headless (recording side: imports rerun).

:func:`snapshot` starts a fresh headless native viewer (the binary of this
rerun-sdk) whose gRPC server listens on 127.0.0.1 only (``--bind``), with
rerun's logs off unless asked for, opens the recording, hides the top panel
and places the plot legends (:func:`tidy_blueprint`), moves the time cursor
to ``at_s`` on the ``sim_time`` timeline, waits until the frame has been
painted, and returns the PNG bytes. It needs a Vulkan driver: on Debian,
``apt-get install -y mesa-vulkan-drivers libvulkan1`` (the software
rasterizer lavapipe is enough); :func:`vulkan_available` tells whether one is installed.
"""

from __future__ import annotations

import os
import shutil
import signal
import sys
import time
from pathlib import Path

__all__ = ["BIND_ADDRESS", "MissingDependency", "NoSuchView", "SnapshotError", "display_problem", "free_port",
           "rerun_executable", "snapshot", "tidy_blueprint", "viewer_command",
           "viewer_environment", "vulkan_available"]


class SnapshotError(RuntimeError):
    """The viewer could not be started or did not produce a picture."""


class MissingDependency(SnapshotError):
    """A system dependency the viewer needs is missing (a Vulkan driver, a display, the viewer binary):
    the command refuses before it writes anything (exit code 4)."""


class NoSuchView(SnapshotError):
    """The view asked for is not in the recording's blueprint (bad input, exit code 2)."""


def display_problem(environ=None) -> str | None:
    """Why a windowed viewer cannot start here (no display to open a window on), or ``None`` when it can.

    On Linux and the BSDs the viewer opens its window through X11 or Wayland and exits at once when
    neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` (nor ``WAYLAND_SOCKET``) is set; macOS and Windows always
    have a display."""
    env = os.environ if environ is None else environ
    if sys.platform in ("darwin", "win32") or any(env.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")):
        return None
    return "no display: neither DISPLAY nor WAYLAND_DISPLAY is set"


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


def _native_binary() -> str | None:
    """The native viewer binary of this rerun-sdk (``rerun_cli/rerun``), started directly so that its
    arguments (``--bind``) and environment are ours; else the ``rerun`` launcher."""
    import importlib.util

    spec = importlib.util.find_spec("rerun_cli")  # the wheel's package holding the binary (located, not imported)
    dirs = list(spec.submodule_search_locations or ()) if spec is not None else []
    native = Path(dirs[0]) / "rerun" if dirs else None
    return str(native) if native is not None and native.is_file() else rerun_executable()


#: The only address the viewer's servers listen on.
BIND_ADDRESS = "127.0.0.1"


def free_port() -> int:
    """A port on :data:`BIND_ADDRESS` that nothing listens on now (a server started a moment later binds it)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((BIND_ADDRESS, 0))
        return int(s.getsockname()[1])


def viewer_command(exe: str, port: int, memory_limit: str = "4GiB") -> list[str]:
    """The headless viewer's command line: its gRPC server on ``BIND_ADDRESS`` only."""
    return [exe, "--headless", "--bind", BIND_ADDRESS, "--port", str(port), "--hide-welcome-screen",
            "--memory-limit", memory_limit, "--threads", "1"]


def viewer_environment(runtime_dir: str, verbose: bool) -> dict[str, str]:
    """The viewer's environment: rerun's logs off (warnings with ``verbose``), no ANSI colours, no analytics,
    a private XDG_RUNTIME_DIR (headless, it has no display session; an unset one is reported twice) and TMPDIR
    (the viewer makes a ``rerun-data-<pid>`` folder there and leaves it behind: ours is removed with it)."""
    env = dict(os.environ)
    env.update(RUST_LOG="warn" if verbose else "off", NO_COLOR="1", RERUN_APP_ONLY="true", TMPDIR=runtime_dir)
    xdg = env.get("XDG_RUNTIME_DIR")
    if not xdg or not os.path.isdir(xdg) or not os.access(xdg, os.W_OK):
        env["XDG_RUNTIME_DIR"] = runtime_dir
    return env


class _Viewer:
    """A headless viewer process of our own: started with :func:`viewer_command`, stopped by its process
    group (the native viewer may start helpers), its stderr kept for error messages unless ``verbose``."""

    def __init__(self, verbose: bool, start_timeout_s: float = 30.0):
        import socket
        import subprocess
        import tempfile  # (imported here, not by the module: every command imports it for its errors)

        exe = _native_binary()
        if exe is None:
            raise MissingDependency("the rerun viewer binary is not installed (it comes with rerun-sdk)")
        self._tmp = tempfile.TemporaryDirectory(prefix="laneless-viewer-")
        os.chmod(self._tmp.name, 0o700)
        self._log = None if verbose else open(Path(self._tmp.name) / "viewer.log", "w+b")
        self.port = free_port()
        self.proc = subprocess.Popen(viewer_command(exe, self.port), env=viewer_environment(self._tmp.name, verbose),
                                     stdin=subprocess.DEVNULL, stdout=self._log or subprocess.DEVNULL,
                                     stderr=self._log if self._log is not None else None, start_new_session=True)
        deadline = time.monotonic() + start_timeout_s
        while True:
            if self.proc.poll() is not None:
                raise MissingDependency(f"the headless rerun viewer exited with code {self.proc.returncode} "
                                    f"before it listened{self.log_tail()}")
            try:
                socket.create_connection((BIND_ADDRESS, self.port), timeout=0.5).close()
                break
            except OSError:
                if time.monotonic() > deadline:
                    self.stop()
                    raise SnapshotError(f"the headless rerun viewer did not listen on {BIND_ADDRESS}:{self.port} "
                                        f"within {start_timeout_s:g} s{self.log_tail()}") from None
                time.sleep(0.1)
        self.url = f"rerun+http://{BIND_ADDRESS}:{self.port}/proxy"

    def log_tail(self, lines: int = 5) -> str:
        if self._log is None:
            return ""
        self._log.flush()
        self._log.seek(0)
        tail = self._log.read().decode(errors="replace").strip().splitlines()[-lines:]
        return (": " + " | ".join(tail)) if tail else ""

    def stop(self) -> None:
        import subprocess

        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
                self.proc.wait(timeout=5)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                try:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.proc.wait(timeout=5)
        if self._log is not None:
            self._log.close()
        self._tmp.cleanup()


#: The viewer's start-up notifications fade after a few seconds: no picture is taken earlier.
NOTIFICATIONS_S = 6.0

#: Legend corners of the time-series views: the spacing errors decay, so the upper right stays empty
#: (and the plots get headroom there, :func:`_headroom`).
_LEGEND_CORNER = "RightTop"
#: A view with more series than this shows no legend (its entries would cover half the plot).
LEGEND_MAX_SERIES = 8


def _headroom(values, share: float = 0.45) -> list[float] | None:
    """A y-range for a plot of ``values`` whose top ``share`` is empty, for the legend."""
    import numpy as np

    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return None
    lo, hi = float(v.min()), float(v.max())
    span = hi - lo if hi > lo else max(abs(hi), 1.0) * 0.1
    lo -= 0.05 * span
    return [lo, lo + (hi - lo + 0.05 * span) / (1.0 - share)]


def tidy_blueprint(bp: dict, rec) -> dict:
    """The recording's blueprint made fit for a picture: the top panel hidden (with it the viewer's
    "Software rasterizer" and "Docker" notices, which no setting turns off), legends in the upper right of
    plots given headroom for them (or none where there are too many series), car ids drawn white."""
    import numpy as np

    from sandbox.io import layout as L

    out = dict(bp)
    out["/top_panel"] = {"PanelBlueprint": {"state": "Hidden"}}
    n_speed_series = rec.n_cars + 2 if rec.n_cars <= 32 else 5
    errors = {k: v for k, v in rec.logged_errors.items() if np.isfinite(v).any()}
    for key, value in bp.items():
        view = value.get("ViewBlueprint") if isinstance(value, dict) else None
        if not view:
            continue
        origin = view.get("space_origin", "")
        if view.get("class_identifier") == "TimeSeries":
            series, rng = None, None
            if origin == L.SPEEDS.query:
                series = n_speed_series
                rng = _headroom(np.concatenate([rec.vy_mps.ravel(), rec.leader_vy_mps, np.abs(rec.vx_mps).max(axis=1)]))
            elif origin == L.LOG10_ROOT.query and errors:
                series = len(errors)
                rng = _headroom(np.log10(np.maximum(np.concatenate(list(errors.values())), 1e-12)))
            elif origin == L.METRICS_ROOT.query and errors and view.get("display_name") == "Spacing errors":
                series = len(errors)
                rng = _headroom(np.concatenate(list(errors.values())))
            visible = series is None or series <= LEGEND_MAX_SERIES
            out[f"{key}/PlotLegend"] = {"PlotLegend": {"corner": _LEGEND_CORNER, "visible": visible}}
            if rng is not None and visible:
                out[f"{key}/ScalarAxis"] = {"ScalarAxis": {"range": rng}}
        elif view.get("class_identifier") == "2D":
            ids = L.CAR_IDS.query.lstrip("/")
            out[f"{key}/ViewContents/overrides/{ids}/visualizers"] = {"ActiveVisualizers": {"instruction_ids": _IDS_RULE}}
            out[f"{key}/ViewContents/overrides/{ids}/visualizers/{_IDS_RULE}"] = {
                "Points2D": {"colors": "#ffffff", "draw_order": 100.0},
                "VisualizerInstruction": {"visualizer_type": "Points2D"}}
    return out


_IDS_RULE = "6c616e65-6c65-7373-0000-000000000001"


def snapshot(path: str | Path, at_s: float | None = None, *, view: str | None = None, settle_s: float = 1.5,
             max_size: int | None = None, timeout_s: float = 60.0, verbose: bool = False, recording=None) -> bytes:
    """PNG bytes of the whole viewer (or of the view named ``view``) showing ``path`` at ``at_s`` seconds
    of simulated time (default: the end of the recording).

    The file is read back first (:func:`sandbox.io.readback.read_recording`, or ``recording`` when given),
    so a file that is not a laneless recording or a time outside it fails at once with a
    :class:`~sandbox.io.readback.RecordingError`, before any viewer starts."""
    from rerun.experimental import ViewerClient

    from sandbox.io.readback import read_recording

    p = Path(path).resolve()
    rec = recording if recording is not None else read_recording(p)
    t = rec.duration_s if at_s is None else min(max(rec.require_time(at_s), rec.start_s), rec.duration_s)
    ok, why = vulkan_available()
    if not ok:
        raise MissingDependency(why)
    started = time.monotonic()
    viewer = _Viewer(verbose)
    try:
        client = ViewerClient(viewer.url)
        deadline = time.monotonic() + timeout_s
        client.open(str(p))
        loaded = None
        while time.monotonic() < deadline:
            state = client.get_state()
            loaded = next((r for r in state.recordings if r.timelines), None)
            if loaded is not None and not state.loading:
                break
            if viewer.proc.poll() is not None:
                raise SnapshotError(f"the viewer exited while loading {p}{viewer.log_tail()}")
            time.sleep(0.2)
        else:
            raise SnapshotError(f"the viewer did not finish loading {p} in {timeout_s:g} s{viewer.log_tail()}")
        try:
            bp = client.get_blueprint(store_id=loaded.store_id).blueprint
            client.set_blueprint(tidy_blueprint(bp, rec), store_id=loaded.store_id)
        except Exception:  # noqa: BLE001 - a picture with the stored blueprint is still a picture
            pass
        client.set_time("sim_time", duration=t, play_state="paused", recording=loaded.store_id)
        view_id = None
        if view is not None:
            names = {v.name: v.view_id for v in client.get_state().views}
            match = [vid for name, vid in names.items() if name == view or name.startswith(view)]
            if not match:
                raise NoSuchView(f"--view {view}: no view of that name (views: {', '.join(sorted(names))})")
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
        viewer.stop()
