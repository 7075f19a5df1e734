"""What one browser sees: the controls (for the one client in control) or a watcher's
read-out, and, for the controller, the proxy gizmo."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..geometry import Pose
from .config import LIVE_MODES, WORKSPACE

#: Length of the gizmo's arrows, [m].
GIZMO_SCALE = 0.25
#: On-screen hints for the one in control (live mode).
HINTS = (
    "*Move the hand*: drag the gizmo's **arrows** (the rings turn it). "
    "*Look*: left-drag orbits, right-drag pans: look away from the cup and alpha falls, "
    "and in mode I the arm slows. *Tracking*: the arm follows the hand only while it is on."
)
#: GUI order of the read-out, the plot and the hints: after every control. The
#: read-out's height changes as it runs (a hold's reason, a stale input, mode S's
#: autonomy line wrap it onto more lines), and controls placed below it would jump while
#: a person reaches for them. (viser's default orders count up from one, for all
#: elements ever added.)
BELOW_CONTROLS = 1e12


def headset_link(console: Any) -> str:
    """The read-out's note on the headset in control: its link's round trip."""
    xr = getattr(console, "xr_clients", {}).get(console.controller_id)
    if xr is None:
        return ""
    rtt = "…" if xr.rtt_ms is None else f"{xr.rtt_ms:.0f} ms"
    return f" · headset in control, link round trip {rtt}"


def autonomy_side(command: Any) -> str:
    """Mode S's read-out: the autonomy's predicted cup and its probability, its alpha
    (its share in the blend) and the shared speed (which follows the user's alpha)."""
    shared = command.shared
    auto = getattr(shared, "auto", None)
    if auto is None or auto.goal < 0:
        return ""
    p = float(auto.probabilities[auto.goal])
    return (
        f"  \nautonomy: cup {auto.goal + 1} (p {p:.2f}) · auto alpha {shared.alpha:.2f} · "
        f"shared speed {shared.speed:.2f}"
    )


class ClientView:
    """One client's GUI (client-scoped: each browser gets its own).

    Args:
        console: The console.
        client: viser's client handle.
        controls: True for the client in control.
    """

    def __init__(self, console: Any, client: Any, controls: bool):
        self.console = console
        self.client = client
        self.controls = False
        self.closed = False
        self.gizmo: Any = None
        self._handles: list[Any] = []
        self._frame = 0
        gui = client.gui
        self.status = gui.add_markdown("")
        self.readout = gui.add_markdown("", order=BELOW_CONTROLS)
        self._handles += [self.status, self.readout]
        self.plot: Any = None
        if console.experiment is None:
            self.plot = self._add_plot()
        self.experiment_ui: Any = None
        if controls:
            self.take_control()
        else:
            self.status.content = "**Watching**: another client controls the arm."

    # -- building ---------------------------------------------------------------------

    def _add_plot(self) -> Any:
        from viser import uplot

        empty = tuple(np.zeros(1) for _ in range(4))
        return self.client.gui.add_uplot(
            data=empty,
            series=(
                uplot.Series(label="t [s]"),
                uplot.Series(label="alpha", stroke="#e03131", width=2, scale="a"),
                uplot.Series(label="d [m]", stroke="#1c7ed6", width=1.5, scale="m"),
                uplot.Series(label="sigma_n [m]", stroke="#2f9e44", width=1.5, scale="m"),
            ),
            scales={"x": uplot.Scale(time=False), "a": uplot.Scale(range=(0.0, 1.0))},
            axes=(
                uplot.Axis(label="time [s]"),
                uplot.Axis(scale="a", label="alpha", side=3, stroke="#e03131"),
                uplot.Axis(scale="m", label="d, sigma_n [m]", side=1, grid={"show": False}),
            ),
            legend=uplot.Legend(show=True, live=True),
            title="confidence (last 10 s)",
            aspect=1.4,
            order=BELOW_CONTROLS + 1,
        )

    def take_control(self) -> None:
        """Make this client the one in control: its camera is the head, it gets the
        gizmo and the buttons."""
        if self.closed:
            return
        if self.controls:  # had it before a headset took it
            self.status.content = self._in_control()
            return
        self.controls = True
        console, gui = self.console, self.client.gui
        self.status.content = self._in_control()
        self.tracking = gui.add_checkbox(
            "Tracking", initial_value=False, hint="The arm follows only while this is on"
        )
        self.gripper = gui.add_button("Close gripper", hint="The proxy's gripper button")
        self._handles += [self.tracking, self.gripper]

        @self.tracking.on_update
        def _(event: Any) -> None:
            # As the client sent it: only a real boolean is taken (a "false" string,
            # truthy, would turn tracking on).
            console.on_button(self.client.client_id, "tracking", self.tracking.value)

        @self.gripper.on_click
        def _(event: Any) -> None:
            closed = not console.input.gripper_closed
            if console.on_button(self.client.client_id, "gripper", closed):
                self.gripper.label = "Open gripper" if closed else "Close gripper"

        self.view_reset = gui.add_button("Reset view", hint="Back to the operator's place")
        self._handles.append(self.view_reset)

        @self.view_reset.on_click
        def _(event: Any) -> None:
            console.reset_view(self.client)

        if console.experiment is None:
            self.mode = gui.add_dropdown(
                "Mode", options=LIVE_MODES, initial_value=console.pipeline.mode.value
            )
            self.reset = gui.add_button("New cup (reset)")
            self.hints = gui.add_markdown(HINTS, order=BELOW_CONTROLS + 2)
            self._handles += [self.mode, self.reset, self.hints]

            @self.mode.on_update
            def _(event: Any) -> None:
                console.on_button(self.client.client_id, "mode", str(self.mode.value))

            @self.reset.on_click
            def _(event: Any) -> None:
                console.on_button(self.client.client_id, "reset")
        else:
            self.experiment_ui = console.experiment.attach(self.client)
        if console.config.operator == "human":
            self._add_gizmo(console.input.proxy)
        else:
            self.status.content = "**Watching a simulated operator** (it drives the arm)."

    def _in_control(self) -> str:
        if self.console.experiment is not None:  # plain words for a subject
            return "**You control the robot.** What you see is what you look at."
        return "**In control**: your view is the operator's head (alpha watches it)."

    def watch(self, why: str) -> None:
        """Control went elsewhere (``why``): this client watches until it comes back."""
        if not self.closed:
            self.status.content = f"**Watching**: {why}."

    def _add_gizmo(self, proxy: Pose | None) -> None:
        console = self.console
        pose = proxy if proxy is not None else Pose.identity()
        self.gizmo = self.client.scene.add_transform_controls(
            "/proxy_gizmo",
            scale=GIZMO_SCALE,
            line_width=3.0,
            position=tuple(pose.position.tolist()),
            wxyz=tuple(pose.wxyz.tolist()),
            translation_limits=WORKSPACE,
            depth_test=False,
        )

        @self.gizmo.on_update
        def _(event: Any) -> None:
            g = self.gizmo
            if not console.on_proxy(self.client.client_id, g.position, g.wxyz):
                last = console.input.proxy
                if last is not None:  # snap back to the last pose taken

                    def snap() -> None:
                        g.position, g.wxyz = last.position, last.wxyz

                    console.post(snap)

    # -- updates ----------------------------------------------------------------------

    def on_reset(self, proxy: Pose | None) -> None:
        """A new episode: the gizmo back at the gripper, the buttons released."""
        if self.closed or not self.controls:
            return
        if self.gizmo is not None and proxy is not None:
            self.gizmo.position, self.gizmo.wxyz = proxy.position, proxy.wxyz
        self.tracking.value = False
        self.gripper.label = "Close gripper"

    def notify(self, title: str, body: str) -> None:
        """Show a notice in this browser."""
        if not self.closed:
            self.client.add_notification(title, body, auto_close_seconds=4.0, color="yellow")

    def refresh(self, command: Any) -> None:
        """Update the read-out (every 3rd frame) and the plot (every 8th)."""
        if self.closed:
            return
        console = self.console
        self._frame += 1
        if console.experiment is not None:  # no cue to the hidden condition
            if self._frame % 15 == 0:
                self.readout.content = headset_link(console).removeprefix(" · ")
            if self.experiment_ui is not None and self._frame % 5 == 0:
                self.experiment_ui.tick()
            return
        if command is not None and self._frame % 3 == 0:
            u = command.user
            why = f" · holds: {command.hold_reason}" if command.hold_reason else ""
            if console.rollout.watchdog.stale and console.config.operator == "human":
                why = (
                    f" · **stale input**: nothing from the browser for "
                    f"{console.config.watchdog.max_age_s:g} s, the arm stops"
                )
            self.readout.content = (
                f"preset **{console.config.preset}** · mode **{command.mode.value}** · "
                f"alpha **{u.alpha:.3f}** · d {u.distance:.3f} m · "
                f"sigma_n {u.sigma_n:.3f} m · speed {command.speed:.2f}{why}"
                f"{autonomy_side(command)}{headset_link(console)}"
            )
        if self.plot is not None and self._frame % 8 == 0:
            data = console.plot_data()
            if data[0].size >= 2:
                self.plot.data = data
