"""The evidence-aware planner's scene layers (ground memory, judged corridors, route): unavailable for the
reference, drawn for the evidence preset, with the cell colours and corridor verdicts the plan holds."""

from __future__ import annotations

import numpy as np
import pytest
import viser

from app.scene import WorkbenchScene
from app.scene.evidence_layers import MUD_RGB, STATUS_RGB
from core.config import Config, with_changes
from core.pipeline import Pipeline
from core.presets import PRESETS
from core.synthetic import Scene, make_frame

EVIDENCE = PRESETS["evidence"].changes


@pytest.fixture(scope="module")
def server():
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


def test_layers_unavailable_without_the_planner(server):
    scene = WorkbenchScene(server)
    result = Pipeline(Config()).run(make_frame(Scene()))
    for key in ("memory", "judged", "route"):
        assert "evidence.enabled" in scene.layers[key].unavailable(result)
    scene.draw(result)                       # draws nothing for them, raises nothing


def test_layers_draw_the_plan(server):
    scene = WorkbenchScene(server)
    result = Pipeline(with_changes(Config(), EVIDENCE)).run(make_frame(Scene(), goal=(10.0, 0.0)))
    sent = scene.draw(result)
    assert {"memory", "judged", "route"} <= set(sent)
    memory, judged = scene.layers["memory"], scene.layers["judged"]
    states = result.evidence.states
    colors = memory.cells.handle.colors
    assert len(colors) == int((states.seen | states.height_known).sum())
    mud = (colors == np.array(MUD_RGB, np.uint8)).all(axis=1)
    assert mud.sum() == int((states.non_navigable & ~states.blocked_geometry).sum())    # the synthetic mud strip
    lines = judged.lines.colors[:, 0, :]
    for status, rgb in STATUS_RGB.items():
        assert ((lines == np.array(rgb, np.uint8)).all(axis=1)).sum() == int((result.evidence.judged.status == status)
                                                                            .sum())
    route = scene.layers["route"]
    assert route.line is not None and len(route.line.points) == len(result.evidence.route) - 1
    assert "cost-to-go" in route.legend(result) and "frames remembered" in memory.legend(result)
    assert scene.draw(result) == []          # unchanged inputs: nothing re-sent
