"""The CPU thread policy (core/threads.py): affinity-sized thread counts, OpenMP's passive wait, a nicer engine."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

import pytest

from core.threads import conditions, lower_priority, resolve_threads, usable_cores


def _python(code: str, **env: str) -> str:
    """Run `code` in a fresh interpreter (nothing imported yet) and return its stdout."""
    full_env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"} | env
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=full_env, timeout=120,
                         check=True)
    return out.stdout.strip()


def test_usable_cores_follow_the_affinity_mask():
    assert usable_cores() == len(os.sched_getaffinity(0))
    assert resolve_threads(3) == 3
    one = _python("import os; os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]}); "
                  "from core.threads import resolve_threads, usable_cores; print(usable_cores(), resolve_threads(0))")
    assert one == "1 1"


def test_importing_the_app_makes_openmp_wait_passively_before_torch_loads():
    out = _python("import os, sys; import app.cli; print(os.environ['OMP_WAIT_POLICY'], 'torch' in sys.modules)")
    assert out == "PASSIVE False"


def test_a_policy_the_user_chose_is_kept():
    assert _python("import os, app; print(os.environ['OMP_WAIT_POLICY'])", OMP_WAIT_POLICY="ACTIVE") == "ACTIVE"


def test_too_late_once_torch_is_loaded():
    out = _python("import torch; from core.threads import prefer_passive_wait; import os; "
                  "print(prefer_passive_wait(), os.environ.get('OMP_WAIT_POLICY'))")
    assert out == "False None"


def test_lower_priority_is_per_thread_and_inherited_by_threads_it_starts():
    base = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    seen: dict[str, int] = {}

    def child() -> None:
        seen["child"] = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())

    def worker() -> None:
        seen["worker"] = lower_priority(3)
        inner = threading.Thread(target=child)
        inner.start()
        inner.join()

    t = threading.Thread(target=worker)
    t.start()
    t.join()
    if seen["worker"] == base:
        pytest.skip("this sandbox does not let a thread change its priority")
    assert seen["worker"] == min(19, base + 3)
    assert seen["child"] == seen["worker"]
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == base   # the caller's thread unchanged


def test_the_session_computes_on_a_nicer_thread(tmp_path):
    from app.session import COMPUTE_NICE, Session
    from core.io import open_source

    session = Session(open_source("sample"), source_name="sample", state_dir=tmp_path)
    try:
        session.wait()
        worker = session._worker
        base = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
        assert os.getpriority(os.PRIO_PROCESS, worker.native_id) == min(19, base + COMPUTE_NICE)
    finally:
        session.close()


def test_conditions_name_what_a_timing_ran_under():
    import torch

    got = conditions()
    assert got["usable_cores"] == usable_cores()
    assert got["torch_threads"] == torch.get_num_threads()
    assert len(got["load_average"]) == 3
    assert {"omp_wait_policy", "nice", "cpu_count"} <= set(got)


def test_chains_run_side_by_side_only_where_the_process_may_use_two_cores():
    code = ("import os, sys; {pin}import app, threading; from core.config import Config, with_changes; "
            "from core.pipeline import Pipeline; from core.synthetic import make_frame; "
            "r = Pipeline(with_changes(Config(), {{'planner.mode': 'VG'}})).run(make_frame()); "
            "print(any(t.name.startswith('vgnav-visual') for t in threading.enumerate()), len(r.vg_lnps) > 0)")
    one_core = "os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]}); "
    assert _python(code.format(pin=one_core)) == "False True"
    if usable_cores() > 1:
        assert _python(code.format(pin="")) == "True True"


def test_pool_workers_end_when_their_parent_is_killed(tmp_path):
    """kill -9 of `vgnav tune` leaves no worker computing a configuration nobody will read."""
    import signal

    from waiting import until

    pid_file = tmp_path / "worker.pid"
    code = ("import sys, time; sys.path.insert(0, 'tests'); from tune_support import pid_then_sleep; "
            "from core.tune.executors import LocalPool; "
            f"LocalPool(1, fn=pid_then_sleep, threads=1).submit({str(pid_file)!r}); time.sleep(300)")
    driver = subprocess.Popen([sys.executable, "-c", code], cwd=os.path.dirname(os.path.dirname(__file__)))
    try:
        until(lambda: pid_file.exists() and pid_file.read_text().isdigit(), seconds=120)
        worker = int(pid_file.read_text())
        os.kill(worker, 0)                                   # the worker is alive, sleeping in its job
        driver.send_signal(signal.SIGKILL)
        driver.wait(10)

        def gone() -> bool:
            try:
                os.kill(worker, 0)
            except ProcessLookupError:
                return True
            return _zombie(worker)

        until(gone, seconds=10)
    finally:
        driver.kill()


def _zombie(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True
