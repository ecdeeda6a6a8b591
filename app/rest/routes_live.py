"""API routes of the live robot (app/live): connect, status, pause, record, the node's parameters and a push.

Connecting opens a connection from the server machine to the URL given (ws:// or wss:// only), so on an
exposed server it needs the token like every request (app/rest/guard.py). Nothing is sent to the robot but
subscriptions and parameter reads, except by POST /api/live/parameters without dry_run.
"""

from __future__ import annotations

from typing import Any, Literal

from fastapi import FastAPI
from pydantic import BaseModel, Field

from core.errors import VGNavError

from ..live import LiveLink, live_link
from .context import Api
from .errors import ApiError, FieldError

_TOPIC = Field(None, min_length=1, max_length=300)


class LiveConnect(BaseModel):
    """A robot to connect to and, optionally, the topics to use (else chosen by message type, as for bags)."""

    model_config = {"extra": "forbid", "strict": True}
    url: str = Field(min_length=1, max_length=2048, description="ws://HOST:PORT or wss://HOST:PORT "
                                                                  "(foxglove_bridge listens on 8765)")
    lidar_topic: str | None = _TOPIC
    camera_topic: str | None = _TOPIC
    pose_topic: str | None = _TOPIC
    color_topic: str | None = _TOPIC
    info_topic: str | None = _TOPIC
    label_topic: str | None = _TOPIC


class LivePause(BaseModel):
    """Freeze the shown frame (true) or follow the stream again (false)."""

    model_config = {"extra": "forbid", "strict": True}
    paused: bool


class LiveRecord(BaseModel):
    """Start or stop recording the chosen channels to an MCAP file in the data folder."""

    model_config = {"extra": "forbid", "strict": True}
    action: Literal["start", "stop"]
    seconds: float | None = Field(None, gt=0.0, le=3600.0, description="stop by itself after this long, s")
    name: str | None = Field(None, min_length=1, max_length=200, description="file name (.mcap) in the data folder")


class LiveParameters(BaseModel):
    """Which node, and whether to only compare (dry_run) or also send what differs."""

    model_config = {"extra": "forbid", "strict": True}
    node: str | None = Field(None, min_length=1, max_length=200,
                             description="ROS 2 node (default vg_nav) or ROS 1 namespace (default: the root)")
    dry_run: bool = Field(False, description="read and compare only; nothing is sent")


def add_routes(app: FastAPI, api: Api) -> None:
    """Add /api/live, /api/live/connect, /api/live/pause, /api/live/record and /api/live/parameters."""
    def link() -> LiveLink:
        return live_link(api.session, data_dir=api.data_dir)

    @app.get("/api/live", tags=["live"])
    def status() -> dict[str, Any]:
        """The link: connection, chosen topics, live rate, frames shown and dropped, frame age (s), decode
        errors by topic, reconnections, the recording, the last parameter plan."""
        live = link()
        plan = live.plan
        return {**live.status(), "plan": None if plan is None else plan.as_dict()}

    @app.post("/api/live/connect", tags=["live"])
    def connect(body: LiveConnect) -> dict[str, Any]:
        """Connect to a robot's Foxglove WebSocket server (foxglove_bridge); its frames become the source."""
        named = {"lidar": body.lidar_topic, "camera": body.camera_topic, "pose": body.pose_topic,
                 "color": body.color_topic, "info": body.info_topic, "labels": body.label_topic}
        try:
            return link().connect(body.url, named=named)
        except VGNavError as exc:
            raise ApiError(422, f"url: {exc}", [FieldError(field="url", message=str(exc))]) from None

    @app.delete("/api/live", tags=["live"])
    def disconnect() -> dict[str, Any]:
        """Disconnect (a recording is finished first); the last frame stays the session's."""
        link().disconnect()
        return link().status()

    @app.post("/api/live/pause", tags=["live"])
    def pause(body: LivePause) -> dict[str, Any]:
        """Freeze the shown frame for tuning, or follow the stream again; the stream goes on either way."""
        link().pause(body.paused)
        return link().status()

    @app.post("/api/live/record", tags=["live"])
    def record(body: LiveRecord) -> dict[str, Any]:
        """Start (optionally for `seconds`) or stop a recording; it opens as a source (POST /api/source)."""
        if body.action == "start":
            link().start_recording(seconds=body.seconds, name=body.name)
        else:
            link().stop_recording()
        return link().status()

    @app.post("/api/live/parameters", tags=["live"])
    def parameters(body: LiveParameters) -> dict[str, Any]:
        """The node's parameters beside the config; unless dry_run, send those that differ (setParameters) and
        read them back: each is accepted, refused, unchanged or missing on the robot."""
        return link().push(node=body.node, dry_run=body.dry_run).as_dict()
