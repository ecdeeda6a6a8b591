"""core/tune without simulations: the search space against the config model, the objectives, and the study loop
(grid, failures, resume, the report's shape, refusals) run on an in-process executor with a fake evaluation."""

from __future__ import annotations

import itertools
import socket
import sys
import threading

import pytest
from sim_worlds import flat_world
from tune_support import InlineExecutor, crashing_trials, fake_ray, fake_trials

from core.config import Config
from core.tune import (
    ExecutorError,
    Metrics,
    RayExecutor,
    SpaceError,
    StudyDefinition,
    StudyError,
    StudyRun,
    best_config,
    errors,
    metrics,
    parse_param,
    parse_space,
    rank_key,
    score,
)
from core.tune.objectives import TrialOutcome
from core.tune.runners import runner_alive

CONFIG_KEYS = {"number", "params", "state", "success_rate", "mud_rate", "slope_rate", "path_m", "profile"}


@pytest.fixture(scope="module")
def tiny():
    return flat_world(start=(-1.0, 0.0, 0.0), goal=(1.5, 0.0))


def definition(params, *, sampler="random", seeds=2, objectives="success") -> StudyDefinition:
    return StudyDefinition(scenarios=("ahead",), mode="G", space=parse_space(params), seeds=seeds, sampler=sampler,
                           objectives=objectives)


# -- the space ---------------------------------------------------------------------------------------------------
def test_params_parse_as_ranges_logs_ints_and_lists() -> None:
    assert parse_param("planner.k_nav=0.5:0.9") == parse_param(" planner.k_nav = 0.5:0.9:linear ")
    k = parse_param("planner.k_nav=0.5:0.9")
    assert (k.low, k.high, k.log, k.integer, k.choices) == (0.5, 0.9, False, False, None)
    assert parse_param("geometry.num_inducing=50:400:log").integer
    assert parse_param("geometry.num_inducing=50:400:log").log
    assert parse_param("planner.k_nav=0.6,0.8").choices == (0.6, 0.8)
    assert parse_param("visual.segmenter.method=auto,labels").choices == ("auto", "labels")
    assert parse_param(parse_param("planner.k_nav=0.6,0.8").text()) == parse_param("planner.k_nav=0.6,0.8")


@pytest.mark.parametrize(("text", "words"), [
    ("planner.k_nv=0.5:0.9", ["planner.k_nv", "unknown parameter", "planner.k_nav"]),
    ("planner.k_nav=0.3:0.9", ["0.3:0.9", "outside", "[0.5, 0.99]"]),
    ("planner.k_nav=0.9:0.5", ["below"]),
    ("planner.k_nav=0:0.9:log", ["outside"]),
    ("motion.k_a=0:5:log", ["log range needs low > 0"]),
    ("geometry.num_inducing=4.5:10", ["whole-number"]),
    ("planner.k_nav=0.6,2.0", ["2.0", "not allowed", "0.99"]),
    ("planner.k_nav=0.6,0.6", ["twice"]),
    ("planner.mode=G,V", ["not searchable", "--mode"]),
    ("planner.k_nav", ["expected PATH=LOW:HIGH"]),
    ("planner.k_nav=a:b", ["'a' is not a number"]),
])
def test_bad_params_name_what_is_wrong(text, words) -> None:
    with pytest.raises(SpaceError) as caught:
        parse_param(text)
    assert all(word in str(caught.value) for word in words), str(caught.value)


def test_an_empty_space_or_a_path_twice_is_refused() -> None:
    with pytest.raises(SpaceError, match="empty"):
        parse_space([])
    with pytest.raises(SpaceError, match="more than once"):
        parse_space(["planner.k_nav=0.5:0.9", "planner.k_nav=0.6,0.7"])
    with pytest.raises(SpaceError, match="grid sampler needs a list"):
        definition(["planner.k_nav=0.5:0.9"], sampler="grid")


# -- the objectives ----------------------------------------------------------------------------------------------
def _outcome(outcome="goal", mud=False, slope=False, path=20.0) -> TrialOutcome:
    return TrialOutcome("s", 0, 0, outcome, mud, slope, path, 10.0)


def test_success_needs_the_goal_without_mud_or_slope() -> None:
    m = metrics([_outcome(), _outcome(mud=True, path=5.0), _outcome(slope=True), _outcome("stuck")])
    assert (m.success_rate, m.mud_rate, m.slope_rate, m.path_m, m.trials) == (0.25, 0.25, 0.25, 20.0, 4)
    assert metrics([_outcome("time limit")]).path_m is None


def test_one_more_success_outweighs_any_path_and_shorter_paths_break_ties() -> None:
    n = 3
    worse = Metrics(n, 1 / 3, 0.0, 0.0, 1.0)
    better = Metrics(n, 2 / 3, 0.0, 0.0, 1e5)
    assert score(better) > score(worse)
    assert score(Metrics(n, 2 / 3, 0, 0, 20.0)) > score(Metrics(n, 2 / 3, 0, 0, 25.0)) > score(Metrics(n, 2 / 3, 0,
                                                                                                         0, None))
    assert sorted([worse, better], key=rank_key) == [better, worse]


# -- the study loop ----------------------------------------------------------------------------------------------
def test_grid_enumerates_exactly_the_grid(tiny, tmp_path) -> None:
    d = definition(["planner.k_nav=0.5,0.7,0.9", "motion.k_a=0.5,1.0"], sampler="grid", seeds=1)
    run = StudyRun(d, tiny, storage=f"sqlite:///{tmp_path / 't.db'}", budget=100, name="grid")
    assert run.budget == 6 and "the grid has 6" in run.notes[0]
    report = run.run(InlineExecutor(slots=3))
    seen = [tuple(sorted(c["params"].items())) for c in report["configurations"]]
    grid = {(("motion.k_a", a), ("planner.k_nav", k)) for k, a in itertools.product((0.5, 0.7, 0.9), (0.5, 1.0))}
    assert len(seen) == 6 and set(seen) == grid
    assert all(c["state"] == "complete" and set(c) == CONFIG_KEYS for c in report["configurations"])
    assert report["best"]["params"]["planner.k_nav"] == 0.7           # succeeds on the shortest path
    assert set(report) == {"study", "storage", "configurations", "best"}


def test_a_crashing_configuration_is_recorded_failed_and_the_study_goes_on(tiny, tmp_path) -> None:
    d = definition(["planner.k_nav=0.5,0.6,0.7,0.8"], sampler="grid", seeds=1)
    run = StudyRun(d, tiny, storage=f"sqlite:///{tmp_path / 't.db'}", budget=4, name="crash")
    report = run.run(InlineExecutor(crashing_trials))
    states = {c["params"]["planner.k_nav"]: c["state"] for c in report["configurations"]}
    assert states == {0.5: "complete", 0.6: "fail", 0.7: "complete", 0.8: "complete"}
    failed = next(c for c in report["configurations"] if c["state"] == "fail")
    assert failed["success_rate"] is None
    assert errors(run.study) == {failed["number"]: "ValueError: engine blew up at k_nav 0.6"}
    assert run.finished() == 4


def test_values_that_do_not_fit_together_fail_that_configuration_only(tiny, tmp_path) -> None:
    d = definition(["sim.plan_rate_hz=5.0,10.0", "sim.control_rate_hz=5.0,10.0"], sampler="grid", seeds=1)
    run = StudyRun(d, tiny, storage=f"sqlite:///{tmp_path / 't.db'}", budget=4)
    report = run.run(InlineExecutor())
    states = {(c["params"]["sim.plan_rate_hz"], c["params"]["sim.control_rate_hz"]): c["state"]
              for c in report["configurations"]}
    assert states == {(5.0, 5.0): "complete", (5.0, 10.0): "complete", (10.0, 5.0): "fail", (10.0, 10.0): "complete"}
    assert "plan_rate_hz (10.0) must be <= control_rate_hz (5.0)" in next(iter(errors(run.study).values()))


def test_each_configuration_runs_every_scenario_and_seed_with_its_values(tiny, tmp_path) -> None:
    d = definition(["planner.k_nav=0.6:0.9"], seeds=3)
    executor = InlineExecutor()
    StudyRun(d, tiny, storage=f"sqlite:///{tmp_path / 't.db'}", budget=4).run(executor)
    assert len(executor.jobs) == 4 and executor.closed_with is False
    for job in executor.jobs:
        assert [(s.scenario, s.index, s.seed) for s in job.specs] == [("ahead", i, 0) for i in range(3)]
        assert job.config["planner"]["mode"] == "G" and 0.6 <= job.config["planner"]["k_nav"] <= 0.9


def test_a_resumed_study_reruns_interrupted_configurations_and_keeps_completed_ones(tiny, tmp_path) -> None:
    from optuna.trial import TrialState

    url, d = f"sqlite:///{tmp_path / 't.db'}", definition(["planner.k_nav=0.5:0.9"])
    first = StudyRun(d, tiny, storage=url, budget=3, name="resume")
    first.run(InlineExecutor())
    dead = first.study.ask()
    value = dead.suggest_float("planner.k_nav", 0.5, 0.9)
    dead.set_user_attr("runner", f"{socket.gethostname()}:999999999:gone")    # a killed run's trial
    assert not runner_alive(dead.user_attrs["runner"])
    again = StudyRun(d, tiny, storage=url, budget=5, name="resume")
    assert again.finished() == 3
    report = again.run(InlineExecutor())
    states = [c["state"] for c in report["configurations"]]
    assert states.count("complete") == 5 and states.count("interrupted") == 1
    rerun = [t for t in again.study.get_trials() if t.user_attrs.get("resumes") == dead.number]
    assert len(rerun) == 1 and rerun[0].state == TrialState.COMPLETE and rerun[0].params["planner.k_nav"] == value
    completed = [t.number for t in again.study.get_trials(states=(TrialState.COMPLETE,))]
    assert len(set(completed)) == 5


def test_a_cancelled_run_stops_asking_and_ends_what_is_in_flight(tiny, tmp_path) -> None:
    cancel = threading.Event()
    release = threading.Event()

    def slow(job):
        cancel.set()                              # cancelled while this one is in flight
        release.wait(10)
        return fake_trials(job)

    executor = InlineExecutor(slow, slots=1)
    run = StudyRun(definition(["planner.k_nav=0.5:0.9"]), tiny, storage=f"sqlite:///{tmp_path / 't.db'}", budget=5)
    try:
        report = run.run(executor, cancel=cancel)
    finally:
        release.set()
    assert executor.closed_with is True and len(executor.jobs) == 1
    assert [c["state"] for c in report["configurations"]] == ["interrupted"]


def test_a_run_cancelled_before_it_submitted_anything_kills_its_workers(tiny, tmp_path) -> None:
    """A cancel that lands before the first configuration is sent must not wait for the pool's workers, which may
    still be starting (seconds of torch import on a busy machine: the DELETE of issue 24 took 4-5 s)."""
    cancel = threading.Event()
    cancel.set()
    executor = InlineExecutor(slots=1)
    run = StudyRun(definition(["planner.k_nav=0.5:0.9"]), tiny, storage=f"sqlite:///{tmp_path / 't.db'}", budget=5)
    report = run.run(executor, cancel=cancel)
    assert executor.closed_with is True and executor.jobs == [] and report["configurations"] == []


def test_another_definition_under_the_same_name_is_refused(tiny, tmp_path) -> None:
    url = f"sqlite:///{tmp_path / 't.db'}"
    StudyRun(definition(["planner.k_nav=0.5:0.9"]), tiny, storage=url, budget=1, name="s").run(InlineExecutor())
    with pytest.raises(StudyError, match="another space"):
        StudyRun(definition(["planner.k_nav=0.5:0.8"]), tiny, storage=url, budget=1, name="s")


@pytest.mark.parametrize(("storage", "budget", "words"), [
    ("sqlite:////no/such/folder/t.db", 1, ["cannot be opened"]),
    ("nosuchdb://host/db", 1, ["cannot be opened"]),
    ("tune.db", 1, ["not a database URL"]),
    ("sqlite:///{tmp}/t.db", 0, ["--budget must be between 1 and 10000, not 0"]),
    ("sqlite:///{tmp}/t.db", 10_001, ["--budget must be between 1 and 10000, not 10001"]),
])
def test_bad_storage_or_budget_is_one_clear_error(tiny, tmp_path, storage, budget, words) -> None:
    with pytest.raises(StudyError) as caught:
        StudyRun(definition(["planner.k_nav=0.5:0.9"]), tiny, storage=storage.format(tmp=tmp_path), budget=budget)
    assert all(w in str(caught.value) for w in words) and "\n" not in str(caught.value)


def test_best_config_is_the_base_with_the_best_values_and_the_mode(tiny, tmp_path) -> None:
    url = f"sqlite:///{tmp_path / 't.db'}"
    d = definition(["planner.k_nav=0.5,0.7,0.9"], sampler="grid")
    run = StudyRun(d, tiny, storage=url, budget=3, name="b")
    run.run(InlineExecutor())
    best = best_config(run.study, d, url)
    assert best.planner.k_nav == 0.7 and best.planner.mode == "G" and best.motion == Config().motion


# -- Ray, through a stand-in module --------------------------------------------------------------------------------
def test_the_ray_adapter_runs_the_same_function_on_the_cluster(tiny, tmp_path, monkeypatch) -> None:
    ray = fake_ray(cpus=3)
    monkeypatch.setitem(sys.modules, "ray", ray)
    head = socket.create_server(("127.0.0.1", 0))                 # the address answers, as a cluster's head does
    address = f"ray://127.0.0.1:{head.getsockname()[1]}"
    executor = RayExecutor(address, fn=fake_trials)
    head.close()
    assert executor.slots == 3 and ray.calls[:2] == [("init", address), ("decorate", {"num_cpus": 1})]
    d = definition(["planner.k_nav=0.5,0.7,0.9"], sampler="grid")
    on_ray = StudyRun(d, tiny, storage=f"sqlite:///{tmp_path / 'a.db'}", budget=3).run(executor)
    inline = StudyRun(d, tiny, storage=f"sqlite:///{tmp_path / 'b.db'}", budget=3).run(InlineExecutor())

    def by_value(report):
        return sorted((c["params"]["planner.k_nav"], c["success_rate"], c["path_m"]) for c in report["configurations"])

    assert by_value(on_ray) == by_value(inline)
    assert sorted(n for call, n in ray.calls if call == "get") == sorted(n for call, n in ray.calls if call == "remote")


def test_an_unreachable_ray_cluster_or_no_ray_is_one_clear_error(monkeypatch, tmp_path) -> None:
    monkeypatch.setitem(sys.modules, "ray", fake_ray(refuse="token authentication is enabled"))
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    monkeypatch.setenv("RAY_TMPDIR", str(tmp_path))              # no `ray start` left an address here
    with socket.socket() as closed:                       # a port nothing listens on: bound, never listening
        closed.bind(("127.0.0.1", 0))
        port = closed.getsockname()[1]
        with pytest.raises(ExecutorError, match=f"at '127.0.0.1:{port}': nothing answers at 127.0.0.1:{port} "):
            RayExecutor(f"127.0.0.1:{port}")
    assert ("init", f"127.0.0.1:{port}") not in sys.modules["ray"].calls     # refused before Ray's long retries
    with socket.create_server(("127.0.0.1", 0)) as listening:    # something answers: Ray's own words are kept
        port = listening.getsockname()[1]
        with pytest.raises(ExecutorError, match=f"at 'ray://127.0.0.1:{port}': token authentication is enabled"):
            RayExecutor(f"ray://127.0.0.1:{port}")
    with pytest.raises(ExecutorError, match="at 'auto': token authentication is enabled"):
        RayExecutor("auto")
    monkeypatch.setitem(sys.modules, "ray", None)          # import ray raises ImportError
    with pytest.raises(ExecutorError, match=r'pip install "vgnav-workbench\[ray\]"'):
        RayExecutor("auto")


def test_ray_auto_with_a_stale_address_file_is_one_clear_error_before_ray_is_asked(monkeypatch, tmp_path) -> None:
    """Issue 24 item 11: a head that died without `ray stop` leaves its address in ray_current_cluster, and
    ray.init('auto') retried it for minutes."""
    ray = fake_ray()
    monkeypatch.setitem(sys.modules, "ray", ray)
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    monkeypatch.setenv("RAY_TMPDIR", str(tmp_path))
    (tmp_path / "ray").mkdir()
    with socket.socket() as closed:
        closed.bind(("127.0.0.1", 0))
        port = closed.getsockname()[1]
        (tmp_path / "ray" / "ray_current_cluster").write_text(f"127.0.0.1:{port}\n")
        with pytest.raises(ExecutorError) as caught:
            RayExecutor("auto")
        monkeypatch.setenv("RAY_ADDRESS", f"127.0.0.1:{port}")   # Ray's own order: the variable first
        with pytest.raises(ExecutorError, match=rf"'auto' \(127.0.0.1:{port}, from RAY_ADDRESS\): nothing answers"):
            RayExecutor("auto")
    text = str(caught.value)
    assert text.startswith(f"cannot reach the Ray cluster at 'auto' (127.0.0.1:{port}, from ") and "\n" not in text
    assert f"nothing answers at 127.0.0.1:{port} (Connection refused)" in text and "ray_current_cluster" in text
    assert "ray stop" in text                                    # says what left the file behind
    assert not [call for call in ray.calls if call[0] == "init"]


def test_the_cli_choices_are_the_engines() -> None:
    from app.commands import tune_cmd
    from core.tune import OBJECTIVES, SAMPLERS

    assert tune_cmd.SAMPLERS == SAMPLERS and tune_cmd.OBJECTIVES == OBJECTIVES
    from app.commands import serve_cmd
    from core.sim.world import STUDY_SCENARIO

    assert tune_cmd.DEFAULT_SCENARIO == serve_cmd.DEFAULT_SIM == STUDY_SCENARIO


def test_a_searched_parameter_beats_the_scenarios_documented_setting(world, tmp_path) -> None:
    url = f"sqlite:///{tmp_path / 't.db'}"
    for params, settings in ((["planner.k_nav=0.5:0.6"], ()), (["motion.k_a=0.5:1.0"], (("planner.k_nav", 0.7),))):
        d = StudyDefinition(scenarios=("paper_hsg",), mode="VG", space=parse_space(params), seeds=1)
        executor = InlineExecutor()
        StudyRun(d, world, storage=url, budget=1).run(executor)
        assert executor.jobs[0].specs[0].settings == settings        # paper_hsg documents k_nav = 0.7


@pytest.mark.parametrize("objectives", ["success", "pareto"])
def test_tpe_searches_past_its_random_start_on_either_objectives(tiny, tmp_path, objectives) -> None:
    d = definition(["planner.k_nav=0.5:0.99", "motion.k_a=0.1:2.0:log"], sampler="tpe", objectives=objectives)
    run = StudyRun(d, tiny, storage=f"sqlite:///{tmp_path / 't.db'}", budget=14)     # TPE starts after 10
    report = run.run(InlineExecutor())
    assert [c["state"] for c in report["configurations"]] == ["complete"] * 14
    best = report["best"]
    assert best["success_rate"] == 1.0 and best["params"]["planner.k_nav"] == min(
        c["params"]["planner.k_nav"] for c in report["configurations"] if c["success_rate"] == 1.0)
    assert len(run.study.directions) == (1 if objectives == "success" else 4)


def _profiled_trials(job) -> list[TrialOutcome]:
    """fake_trials with a profile per trial: 1 s of engine and 0.5 s of camera rendering each."""
    return [TrialOutcome(**{**o.to_dict(), "profile": {"wall": 2.0, "engine": 1.0, "render_camera": 0.5}})
            for o in fake_trials(job)]


def test_each_configuration_reports_its_trials_profile(tiny, tmp_path) -> None:
    """The per-configuration record of `vgnav tune --json` sums its trials' profiles (s by part); outcomes stay
    what they were (the profile is no part of an outcome's identity)."""
    d = definition(["planner.k_nav=0.5,0.9"], sampler="grid", seeds=3)
    report = StudyRun(d, tiny, storage=f"sqlite:///{tmp_path / 'p.db'}", budget=2, name="p").run(
        InlineExecutor(fn=_profiled_trials))
    for row in report["configurations"]:
        assert row["profile"] == {"wall": 6.0, "engine": 3.0, "render_camera": 1.5}
    a = TrialOutcome("s", 0, 0, "goal", False, False, 1.0, 2.0, profile={"engine": 1.0})
    assert a == TrialOutcome("s", 0, 0, "goal", False, False, 1.0, 2.0) and "profile" not in a.to_dict()
