"""The VG-LNP cost C_vg is written once (core.config.c_vg_rule, the help of planner.k_nav): the parameter's GUI
hint, the method tour and the VG-LNP legend all show that text."""

from __future__ import annotations

import viser

from app.panels.params import hint_for
from app.scene import WorkbenchScene
from app.tour import STEPS
from core.config import Config, c_vg_rule, iter_params, with_changes
from core.pipeline import Pipeline


def test_hint_tour_and_legend_show_the_one_c_vg_rule(frame):
    k_nav = next(s for s in iter_params() if s.path == "planner.k_nav")
    assert c_vg_rule() in hint_for(k_nav)
    result = Pipeline(with_changes(Config(), {"planner.k_nav": 0.7})).run(frame)
    vg_step = next(step for step in STEPS if "C_vg" in step.text(result))
    assert f"**{c_vg_rule()}** (k_nav = 0.7)" in vg_step.text(result)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        legend = WorkbenchScene(server).layers["vg_lnps"].legend(result)
    finally:
        server.stop()
    assert c_vg_rule(0.7) in legend and "0.30 C_g if navigable" in legend
