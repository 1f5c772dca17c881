"""The web view: MuJoCo Studio's web viewer (`mujoco.studio.launch_web`), kept on loopback.

The browser renders the scene itself (WebAssembly, WebGL) from the model and a 60 Hz state
stream; the ghost target and the force arrow travel as the viewer's extra geoms, the status
panel as a Dear ImGui window that the viewer streams with its UI.

Loopback by default. mujoco-studio 4.0.1 binds `'::'` (every interface) unconditionally and
has no authentication: `WebViewer.__init__` sets its host and binds in the same breath, so
the host cannot be changed on the viewer. We replace `web_server.bind_public_socket`, the one
function it binds through, for this process (the view's own process: nothing else here
serves) with one that binds the host we choose. A loopback-only proxy in front was the other
way, and it would leave the viewer's own port open on every interface, the thing to avoid.
The replacement names the function it wraps, so an upgrade that renames it fails loudly at
start (and the view test checks the bound address), never silently exposes the viewer.
"""

# no `from __future__ import annotations`: the studio reads the handlers' annotations

import threading
import time

import mujoco

from acef.errors import InputError

LOOPBACK = "127.0.0.1"
START_TIMEOUT_S = 30.0


def _bind_on(host: str) -> None:
    """Make the studio web viewer of this process bind `host` instead of every interface."""
    from mujoco.studio import web_viewer
    from mujoco.studio.web import web_server

    original = getattr(web_server, "_acef_original_bind", None) or web_server.bind_public_socket
    web_server._acef_original_bind = original  # type: ignore[attr-defined]

    def bind(_ignored_host: str, port: int = 0):
        return original(host, port)

    web_server.bind_public_socket = bind
    web_viewer._print_url_banner = lambda *_: None  # acef prints the one true URL itself


def url_for(host: str, port: int) -> str:
    shown = "127.0.0.1" if host in (LOOPBACK, "localhost") else (
        f"[{host}]" if ":" in host else host)
    return f"http://{shown}:{port}/"


class WebView:
    """The viewer in this process's threads; `show` hands it a new frame."""

    def __init__(self, model: mujoco.MjModel, camera: dict, host: str = LOOPBACK,
                 port: int = 0, title: str = "acef"):
        from mujoco.studio import launch_web, messages, plugin, viewer_protocol
        from mujoco.studio.dear_imgui import dear_imgui as imgui

        _bind_on(host)
        started = threading.Event()
        latest: list = [[], []]  # geoms, lines: replaced whole by `show`

        class Overlay(plugin.ViewerPlugin):
            """Viewer side: camera at start, markers each update, the panel each frame."""

            @messages.handler
            def on_init(self, event: viewer_protocol.ViewerInitEvent) -> None:
                started.set()

            @messages.handler
            def on_model(self, event: messages.PostModelEvent) -> None:
                cam = self.viewer.camera
                cam.type = int(mujoco.mjtCamera.mjCAMERA_FREE)
                cam.lookat[:] = camera["lookat"]
                cam.distance, cam.azimuth, cam.elevation = (
                    camera["distance"], camera["azimuth"], camera["elevation"])
                self.viewer.vis_options.sitegroup[:] = 0  # robosuite's long grip-site lines

            @messages.handler
            def on_update(self, event: messages.UpdateEvent) -> None:
                self.viewer.extra_geoms[:] = latest[0]

            @messages.handler
            def on_gui(self, event: messages.BuildGuiEvent) -> None:
                imgui.SetNextWindowPos(imgui.Vec2(10, 10))
                imgui.SetNextWindowBgAlpha(0.75)
                flags = sum(int(f.value) for f in (
                    imgui.WindowFlags.NoDecoration, imgui.WindowFlags.AlwaysAutoResize,
                    imgui.WindowFlags.NoFocusOnAppearing, imgui.WindowFlags.NoNav))
                imgui.Begin("acef status", None, flags)
                for i, line in enumerate(latest[1]):
                    if i == 0:
                        imgui.TextColored(imgui.Vec4(0.0, 0.45, 0.1, 1.0), line)
                    elif line.startswith("RECORDING"):
                        imgui.TextColored(imgui.Vec4(0.85, 0.1, 0.1, 1.0), line)
                    else:
                        imgui.Text(line)
                imgui.End()

        self._latest = latest
        self.overlay = Overlay()
        config = viewer_protocol.ViewerConfig(title=title, gfx="web", http_port=port,
                                              open_browser=False)
        self.handle = launch_web.launch(config, plugins=[self.overlay])
        deadline = time.monotonic() + START_TIMEOUT_S
        try:  # a viewer thread that failed (a port taken) re-raises in is_running
            while not started.wait(0.1):
                if not self.handle.is_running() or time.monotonic() > deadline:
                    raise InputError("the web view did not start")
        except (OSError, RuntimeError) as exc:
            raise InputError(f"the web view could not serve on {host}:{port or 'a free port'} "
                             f"({exc}): choose another --view-port") from exc
        self.model = model
        self.data = mujoco.MjData(model)
        self.handle.set_model(model, data=self.data)
        self.url = url_for(host, self.overlay.viewer.port)

    def running(self) -> bool:
        return self.handle.is_running()

    def show(self, data: mujoco.MjData, geoms: list, lines: list[str]) -> None:
        mujoco.mj_copyData(self.data, self.model, data)
        self._latest[:] = [geoms, lines]
        self.handle.sync(self.model, self.data)

    def close(self) -> None:
        self.handle.close()

