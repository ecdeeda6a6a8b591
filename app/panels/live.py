"""The Frames tab's live robot box: connect to a Foxglove WebSocket server, follow or freeze its frames,
record them, and send the config to the node (a diff first; nothing goes out before the confirming click)."""

from __future__ import annotations

import html
import threading
from collections.abc import Callable

import viser

from core.errors import VGNavError

from ..live import LiveLink

DEFAULT_URL = "ws://127.0.0.1:8765"
REFRESH_S = 0.5


def status_markdown(status: dict) -> str:
    """The link's status in a few markdown lines: connection, rate, frames shown / dropped, age, errors."""
    if status.get("url") is None:
        return "*Not connected.* Give the robot's `ws://HOST:8765` (foxglove_bridge) and Connect."
    state = "**connected**" if status["connected"] else f"**{html.escape(status['state'])}**"
    lines = [f"{state} to `{status['url']}`" + (" &middot; **paused** (frame frozen)" if status["paused"] else "")]
    if status["connected"] and not status.get("streams"):
        lines.append(status.get("choice_error") or "choosing topics from the first messages...")
    elif status.get("streams"):
        lines.append("topics: " + " &middot; ".join(f"{role} `{topic}`" for role, topic in status["streams"].items()))
    age = status.get("frame_age_s")
    dropped = status["dropped"] + sum(status.get("sync_dropped", {}).values())
    lines.append(f"live rate {status['live_rate_hz']:.1f} Hz &middot; shown {status['shown']} &middot; dropped "
                 f"{dropped} &middot; frame age " + ("-" if age is None else f"{age:.2f} s"))
    if not status["connected"] and status.get("showing_live"):
        lines.append("the last frame stays on screen while the link reconnects")
    errors = status.get("decode_errors", {})
    if errors:
        lines.append("decode errors: " + ", ".join(f"`{t}` {n}" for t, n in errors.items()))
    for text, count in list(status.get("frame_errors", {}).items())[:2]:
        lines.append(f"frame errors ({count}): {html.escape(text)}")
    if status.get("reconnects"):
        lines.append(f"reconnected {status['reconnects']} time(s)")
    recording = status.get("recording")
    if recording:
        lines.append(f"recording `{recording['file']}`: {recording['seconds']:.0f} s, {recording['messages']} msgs")
    elif status.get("last_recording"):
        lines.append(f"last recording: `{status['last_recording']}` (in the data folder)")
    return "\n\n".join(lines)


def plan_markdown(plan_dict: dict, *, sent: bool) -> str:
    """The diff (before sending) or the outcome (after) as a markdown table."""
    rows = [c for c in plan_dict["changes"] if c["outcome"] != "unchanged"]
    counts = ", ".join(f"{n} {k}" for k, n in sorted(plan_dict["counts"].items()))
    head = f"ROS {plan_dict['ros']} node at `{plan_dict['url']}`: {counts}"
    if not rows:
        body = "\n\nThe robot holds the config's values."
    else:
        body = "\n\n| parameter | robot | config | |\n|---|---|---|---|\n" + "\n".join(
            f"| `{c['name']}` | {c['robot']} | {c['ours']} | {c['outcome']} |" for c in rows)
    notes = "".join(f"\n\n{html.escape(n)}" for n in plan_dict["notes"])
    return ("**Sent.** " if sent else "**Not sent yet.** ") + head + body + notes


class LivePanel:
    """URL, connect / disconnect, pause, record, send to robot; refreshed twice a second."""

    def __init__(self, gui: viser.GuiApi, link: LiveLink, *, on_error: Callable[[str], None],
                 open_source: Callable[[str], bool]) -> None:
        self.link, self._on_error, self._open = link, on_error, open_source
        self.url = gui.add_text("Robot URL", DEFAULT_URL, hint="ws:// or wss:// address of the robot's Foxglove "
                                                                 "WebSocket server (foxglove_bridge: port 8765).")
        self.connect_buttons = gui.add_button_group("Robot", ("Connect", "Disconnect"))
        self.follow = gui.add_button_group("Live frames", ("Pause", "Follow"))
        self.record_buttons = gui.add_button_group("Record (MCAP)", ("Record", "Stop", "Open recording"))
        self.send_button = gui.add_button("Send to robot...", icon=viser.Icon.SEND,
                                          hint="Read the node's parameters and show what differs from the config; "
                                               "nothing is sent before you confirm.")
        self.confirm = gui.add_button("Confirm: send", visible=False, color="red")
        # Below the buttons: its height changes with the status, and buttons that move are hard to click.
        self.info = gui.add_markdown(status_markdown(link.status()))
        self.plan_info = gui.add_markdown("")
        self._shown = ""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._refresh_loop, name="vgnav-live-panel", daemon=True)
        self._thread.start()

        @self.connect_buttons.on_click
        def _(event: viser.GuiEvent) -> None:
            if self.connect_buttons.value == "Connect":
                self._run(lambda: link.connect(self.url.value.strip()))
            else:
                self._run(link.disconnect)

        @self.follow.on_click
        def _(event: viser.GuiEvent) -> None:
            link.pause(self.follow.value == "Pause")
            self.refresh()

        @self.record_buttons.on_click
        def _(event: viser.GuiEvent) -> None:
            choice = self.record_buttons.value
            if choice == "Record":
                self._run(link.start_recording)
            elif choice == "Stop":
                self._run(link.stop_recording)
            elif link.last_recording is None:
                self._on_error("no recording yet: Record, then Stop")
            else:
                self._open(link.last_recording)

        @self.send_button.on_click
        def _(event: viser.GuiEvent) -> None:
            self._run(self._show_plan)

        @self.confirm.on_click
        def _(event: viser.GuiEvent) -> None:
            self.confirm.visible = False
            self._run(self._send)

    def _run(self, action: Callable[[], object]) -> None:
        try:
            action()
        except VGNavError as exc:
            self._on_error(str(exc))
        else:
            self._on_error("")
        self.refresh()

    def _show_plan(self) -> None:
        plan = self.link.parameters()
        count = plan.counts().get("to send", 0)
        self.plan_info.content = plan_markdown(plan.as_dict(), sent=False)
        self.confirm.label = f"Confirm: send {count} change(s) to the robot"
        self.confirm.visible = count > 0

    def _send(self) -> None:
        plan = self.link.push()
        self.plan_info.content = plan_markdown(plan.as_dict(), sent=True)

    def refresh(self) -> None:
        """Show the link's status now (only when it changed)."""
        text = status_markdown(self.link.status())
        if text != self._shown:
            self._shown = text
            self.info.content = text

    def _refresh_loop(self) -> None:
        while not self._stop.wait(REFRESH_S):
            try:
                self.refresh()
            except Exception:       # a refresh must never end the loop (a client gone mid-update)
                continue

    def close(self) -> None:
        """Stop refreshing and disconnect the robot."""
        self._stop.set()
        self.link.close()
