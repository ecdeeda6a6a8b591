"""The workbench's live robot: a session's link to a Foxglove WebSocket server (app/live/link.py)."""

from .link import LiveLink, live_link
from .source import RobotSource

__all__ = ["LiveLink", "RobotSource", "live_link"]
