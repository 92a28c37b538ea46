"""The viser 3D/trace view: the transmitter, the beam and its sweep in real time, the detector at
its estimated (L, theta), measured points coloured by deviation, the interpolated deviation
surface with its colour scale, live controller traces (theta, theta_ref, voltage, current, PSD h)
in viser's uPlot, and job controls.

It is a client of the public API only (frontend/client.py): a poller thread reads documents and
updates the scene inside ``server.atomic()``; GUI callbacks only submit commands over HTTP and
return (STYLE.md pattern 8). Bound to 127.0.0.1 unless told otherwise.

    LASERALIGN_TOKEN=... python -m frontend.viser_view --api http://127.0.0.1:8000 --port 8080

The token (``LASERALIGN_TOKEN``, or the in-memory one `laseralign serve` hands over) is never shown
in the page: viser's GUI is visible to every browser that opens the view.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading

import numpy as np
import viser

from frontend import scene
from frontend.client import ApiClient, ApiError, TelemetryStream

SWEEP_TRAIL_S = 1.0


class ViserView:
    def __init__(self, api_url: str, host: str = "127.0.0.1", port: int = 8080, token: str | None = None,
                 poll_s: float = 0.25, ca_file: str | None = None):
        self.api = ApiClient(api_url, token, ca_file=ca_file)
        self.api_url = api_url
        self.host, self.port, self.poll_s = host, port, poll_s
        self.server: viser.ViserServer | None = None
        self.stream = TelemetryStream(api_url, token=token, ca_file=ca_file)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="viser-poll", daemon=True)
        self._job_sig = None
        self.job: dict | None = None
        self.points: list[dict] = []
        self.updates = 0  # scene refreshes done (for tests and the status line)
        self.last_error = ""

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    # ---- lifecycle --------------------------------------------------------------------------
    def start(self) -> ViserView:
        self.server = viser.ViserServer(host=self.host, port=self.port, label="laseralign 3D view", verbose=False)
        self._build()
        self.stream.start()
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.stream.stop()
        if self.server is not None:
            self.server.stop()

    # ---- GUI and scene skeleton ------------------------------------------------------------------
    def _build(self) -> None:
        s = self.server
        s.scene.set_up_direction("+z")
        # the HDRI presets are downloaded by the browser: on a site network with no internet use plain lights
        s.scene.configure_environment_map(hdri=None)
        s.scene.add_light_ambient("/light/ambient", intensity=1.2)
        s.scene.add_light_directional("/light/sun", intensity=1.5, position=(-3.0, -4.0, 10.0))
        s.initial_camera.position = (-6.0, -8.0, 7.0)
        s.initial_camera.look_at = (1.5, 1.5, 0.0)
        s.scene.add_grid("/floor", width=20.0, height=20.0, cell_size=1.0, position=(0.0, 0.0, 0.0))
        gui = s.gui
        self.status_md = gui.add_markdown("**laseralign** · connecting…")
        with gui.add_folder("Job controls"):
            self.btn_confirm = gui.add_button("Confirm placement", color="blue")
            row = gui.add_button_group("Job", options=("Pause", "Resume", "Cancel"))
            self.cmd_md = gui.add_markdown("")
        self.btn_confirm.on_click(lambda _e: self._command("confirm"))
        row.on_click(lambda e: self._command(e.target.value.lower()))
        with gui.add_folder("Deviation colour scale"):
            gui.add_image(scene.colour_bar(), label="high (top) to low")
            self.scale_md = gui.add_markdown("no measured points yet")
        t0 = np.zeros(2)
        lin = {"scales": {"x": {"time": False}}}
        self.plot_theta = gui.add_uplot(
            (t0, t0, t0), ({"label": "t (s)"}, {"label": "θ (mrad)", "stroke": "#0b5cad"},
                           {"label": "θ_ref (mrad)", "stroke": "#bf8700"}), title="Head angle", aspect=1.6, **lin)
        self.plot_drive = gui.add_uplot(
            (t0, t0, t0), ({"label": "t (s)"}, {"label": "voltage (V)", "stroke": "#8250df"},
                           {"label": "current (A)", "stroke": "#1a7f37"}), title="Drive", aspect=1.6, **lin)
        self.plot_psd = gui.add_uplot((t0, t0), ({"label": "t (s)"}, {"label": "PSD h (mm)", "stroke": "#cf222e"}),
                                      title="PSD h (last point)", aspect=1.6, **lin)
        self.tx_node = s.scene.add_box("/transmitter", dimensions=(0.25, 0.25, 0.3), color=(130, 80, 223),
                                       position=(0.0, 0.0, 0.15))
        self.beam = s.scene.add_line_segments("/beam", scene.beam_segment((0, 0), 0, 0, 1.0), (255, 40, 30),
                                              thickness=0.02)
        self.sweep = s.scene.add_line_segments("/sweep", np.zeros((1, 2, 3)), (255, 150, 130), thickness=0.006)
        self.detector = s.scene.add_box("/detector", dimensions=(0.12, 0.05, 0.12), color=(20, 20, 20),
                                        position=(0.0, 0.0, scene.BEAM_HEIGHT_M), visible=False)

    def _command(self, name: str) -> None:
        """A GUI event becomes one HTTP command to the backend; nothing else happens here."""
        if self.job is None:
            self.cmd_md.content = "no job"
            return
        try:
            self.api.post(f"/api/v1/jobs/{self.job['id']}/{name}")
            self.cmd_md.content = f"{name}: sent"
        except ApiError as exc:
            self.cmd_md.content = f"{name}: {exc}"

    # ---- the poller ---------------------------------------------------------------------------
    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                self.refresh()
                self.last_error = ""
            except ApiError as exc:
                self.last_error = str(exc)
                self.status_md.content = f"**laseralign** · API unreachable: {exc}"
            self._stop.wait(self.poll_s)

    def refresh(self) -> None:
        jobs = self.api.get("/api/v1/jobs?limit=1")["data"]
        devices = self.api.get("/api/v1/devices")["devices"]
        dev = devices.get("default") or next(iter(devices.values()), {})
        self.job = jobs[0] if jobs else None
        job = self.job
        sig = (job["id"], job["state"], job["points_done"], job.get("current_point")) if job else None
        points_changed = sig != self._job_sig
        if points_changed and job:
            self.points = self.api.get(f"/api/v1/jobs/{job['id']}/points")
            n_meas = sum(p["state"] == "measured" for p in self.points)
            self._results = self.api.get(f"/api/v1/jobs/{job['id']}/results") if n_meas >= 3 else {}
            self._psd = self._last_psd(job["id"])
        self._job_sig = sig
        tel = self.stream.snapshot()
        with self.server.atomic():
            self._draw_beam(job, dev, tel)
            if points_changed and job:
                self._draw_points(job)
            self._draw_plots(tel)
            self._draw_status(job, dev)
        self.updates += 1

    def _last_psd(self, job_id: int):
        done = [p for p in self.points if p["state"] in ("measured", "failed")]
        if not done:
            return None
        docs = self.api.get(f"/api/v1/jobs/{job_id}/traces?point={done[-1]['index']}")["documents"]
        return next((d for d in docs if d.get("kind") == "event" and d.get("stream") == "psd"), None)

    # ---- drawing (called inside server.atomic()) ---------------------------------------------------
    def _tx(self, job) -> tuple[tuple[float, float], float]:
        if not job:
            return (0.0, 0.0), 0.0
        spec = job["spec"]
        return (spec["transmitter_x_mm"], spec["transmitter_y_mm"]), spec["transmitter_heading_rad"]

    def _beam_length_m(self, tx_mm) -> float:
        if not self.points:
            return 5.0
        d = [np.hypot(p["x_mm"] - tx_mm[0], p["y_mm"] - tx_mm[1]) / 1000.0 for p in self.points]
        return 1.15 * max(d + [1.0])

    def _draw_beam(self, job, dev, tel) -> None:
        tx_mm, heading = self._tx(job)
        self.tx_node.position = (tx_mm[0] / 1000.0, tx_mm[1] / 1000.0, 0.15)
        theta = tel["theta_rad"][-1] if tel["theta_rad"] else float(dev.get("theta_rad") or 0.0)
        length = self._beam_length_m(tx_mm)
        self.beam.points = scene.beam_segment(tx_mm, heading, theta, length)
        self.beam.visible = bool(dev.get("laser_on")) or bool(tel["theta_rad"])
        trail = np.asarray(tel["theta_rad"][-int(SWEEP_TRAIL_S * 500):][::20])
        if len(trail):
            self.sweep.points = scene.sweep_fan(tx_mm, heading, trail, length)

    def _draw_points(self, job) -> None:
        s = self.server
        tx_mm, heading = self._tx(job)
        dev = scene.deviations_by_index(self._results)
        xy = np.array([[p["x_mm"], p["y_mm"]] for p in self.points]) if self.points else np.zeros((0, 2))
        if len(xy):
            measured = np.array([p["index"] in dev for p in self.points])
            d = np.array([dev.get(p["index"], 0.0) for p in self.points])
            rgb, lim = scene.deviation_colours(d[measured]) if measured.any() else (None, 0.0)
            colours = np.full((len(xy), 3), 150, dtype=np.uint8)
            if rgb is not None:
                colours[measured] = rgb
            exag = scene.exaggeration(xy[measured], d[measured]) if measured.any() else 0.0
            pos = np.column_stack([xy / 1000.0, d * exag + 0.02])
            s.scene.add_point_cloud("/points", pos.astype(np.float32), colours, point_size=0.12,
                                    point_shape="circle")
            centre = xy.mean(axis=0) / 1000.0
            span = max(float(np.ptp(xy, axis=0).max()) / 1000.0, 2.0)
            s.initial_camera.look_at = (float(centre[0]), float(centre[1]), 0.0)
            s.initial_camera.position = (float(centre[0]) - 0.9 * span, float(centre[1]) - 1.3 * span, 1.1 * span)
            mesh = scene.surface_mesh(xy[measured], d[measured], exag) if measured.sum() >= 3 else None
            if mesh is not None:
                import trimesh

                v, f, c = mesh
                s.scene.add_mesh_trimesh("/surface", trimesh.Trimesh(v, f, vertex_colors=c, process=False))
                self.scale_md.content = (f"least-squares deviation: red **+{lim:.3f} mm**, white 0, blue "
                                         f"**−{lim:.3f} mm** · height ×{exag * 1000:.0f}")
        last = next((p for p in reversed(self.points) if p.get("distance_m") is not None), None)
        if last is not None:
            self.detector.position = tuple(scene.detector_position_m(tx_mm, heading, last["distance_m"],
                                                                      last["bearing_rad"]))
            self.detector.visible = True

    def _draw_plots(self, tel) -> None:
        if len(tel["t_s"]) >= 2:
            t = np.asarray(tel["t_s"], dtype=float)
            self.plot_theta.data = (t, np.asarray(tel["theta_rad"]) * 1e3, np.asarray(tel["theta_ref_rad"]) * 1e3)
            self.plot_drive.data = (t, np.asarray(tel["voltage_v"], dtype=float),
                                    np.asarray(tel["current_a"], dtype=float))
        psd = getattr(self, "_psd", None)
        if psd and len(psd["t_arrival_s"]) >= 2:
            h = np.array([np.nan if v is None else v for v in psd["h_mm"]], dtype=float)
            self.plot_psd.data = (np.asarray(psd["t_arrival_s"], dtype=float), h)

    def _draw_status(self, job, dev) -> None:
        laser = "ON" if dev.get("laser_on") else "off"
        if job:
            prompt = f" · *{job['prompt']['text']}*" if job.get("prompt") else ""
            line = (f"**Job {job['id']}** · {job['state']} · point {job['points_done']} of {job['points_total']}"
                    f"{prompt}")
        else:
            line = "no job yet"
        mode = dev.get("mode", "—")
        self.status_md.content = f"{line}  \nlaser {laser} · motor {mode} · {self.stream.samples} samples"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m frontend.viser_view", description=__doc__.splitlines()[0])
    p.add_argument("--api", default="http://127.0.0.1:8000", help="base URL of the laseralign API")
    p.add_argument("--host", default="127.0.0.1", help="bind address (default loopback)")
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--ca-file", default=os.environ.get("LASERALIGN_CA_FILE"),
                   help="the service's TLS certificate, to verify an https --api")
    p.add_argument("--exit-with-stdin", action="store_true",
                   help="exit when standard input closes (laseralign serve holds it open: the view never outlives "
                        "the service, however the service ends)")
    args = p.parse_args(argv)
    # the bearer token comes from the environment only: a command line is visible to every user (ps)
    view = ViserView(args.api, args.host, args.port, os.environ.get("LASERALIGN_TOKEN"), ca_file=args.ca_file).start()
    print(f"laseralign 3D view: {view.url}", flush=True)
    done = threading.Event()
    if args.exit_with_stdin:
        # the kernel closes the pipe when the service ends, also on SIGTERM (uvicorn re-raises it, so the
        # service's own clean-up may not run) and on kill -9
        threading.Thread(target=lambda: (sys.stdin.buffer.read(), done.set()), daemon=True).start()
    try:
        while not done.wait(3600):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        view.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
