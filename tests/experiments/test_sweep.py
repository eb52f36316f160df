"""The sweep's progress in the log when no bar is shown: jobs done, time left."""

import logging
from pathlib import Path

from emgdz.experiments import sweep


def test_progress_lines_give_the_time_left_and_end_with_finished(caplog, monkeypatch):
    clock = iter([0.0, 5.0, 20.0, 21.0, 40.0])            # t0, then one per finished job
    monkeypatch.setattr(sweep.time, "perf_counter", lambda: next(clock))
    eta = sweep._Eta(Path("/runs/x/jobs"), 4)
    with caplog.at_level(logging.INFO, logger="emgdz"):
        for _ in range(4):
            eta.step()
    lines = [r.getMessage() for r in caplog.records]
    # job 1 at 5 s: within 10 s of the start, not logged; job 2 at 20 s: 2/4, 20 s left;
    # job 3 at 21 s: too soon; job 4: the last, always logged
    assert lines == ["sweep jobs: 2/4 jobs done, 20 s elapsed, about 20 s left",
                     "sweep jobs: 4/4 jobs done, 40 s elapsed, finished"]
    assert sweep._span(123) == "2 min 03 s"


def test_time_left_waits_until_each_worker_has_finished_a_task(caplog, monkeypatch):
    # two workers, tasks of 5 jobs: the first task ends at 21 s while the other worker's
    # is nearly done; a rate from it alone would say 21 s / 5 jobs * 15 = 63 s left
    clock = iter([0.0, 21.0, 24.0, 45.0, 48.0])
    monkeypatch.setattr(sweep.time, "perf_counter", lambda: next(clock))
    eta = sweep._Eta(Path("/runs/x/jobs"), 20, n_tasks=4, workers=2)
    with caplog.at_level(logging.INFO, logger="emgdz"):
        for _ in range(4):
            eta.step(5)
    lines = [r.getMessage() for r in caplog.records]
    assert lines == [
        "sweep jobs: 5/20 jobs done, 21 s elapsed, time left estimated once each worker "
        "has finished a task",
        "sweep jobs: 15/20 jobs done, 45 s elapsed, about 15 s left",
        "sweep jobs: 20/20 jobs done, 48 s elapsed, finished"]


def test_one_worker_estimates_after_its_first_task(caplog, monkeypatch):
    clock = iter([0.0, 12.0, 24.0])
    monkeypatch.setattr(sweep.time, "perf_counter", lambda: next(clock))
    eta = sweep._Eta(Path("/runs/x/jobs"), 4, n_tasks=2, workers=1)
    with caplog.at_level(logging.INFO, logger="emgdz"):
        eta.step(2)
        eta.step(2)
    assert [r.getMessage() for r in caplog.records] == [
        "sweep jobs: 2/4 jobs done, 12 s elapsed, about 12 s left",
        "sweep jobs: 4/4 jobs done, 24 s elapsed, finished"]


def _repeating_job(job, context):
    for _ in range(3):
        logging.getLogger("emgdz").info("the same line")
    return {"value": 1}


def test_a_task_prints_its_pending_repeat_count_before_its_results(tmp_path):
    """A worker's collapsed repeats are counted at the end of its task, not at its exit
    (which came after the sweep's "finished")."""
    import io

    from emgdz.cli.common import CollapsingHandler

    buf = io.StringIO()
    h = CollapsingHandler(buf)
    h.setFormatter(logging.Formatter("%(message)s"))
    lg = logging.getLogger("emgdz")
    old_level = lg.level
    lg.addHandler(h)
    lg.setLevel(logging.INFO)
    try:
        job = sweep.Job("rep", "S1", "m")
        sweep._run_task(_repeating_job, [job], {job.key: {}}, str(tmp_path), ["k"])
        lines = buf.getvalue().splitlines()
    finally:
        lg.removeHandler(h)
        lg.setLevel(old_level)
    assert lines == ["the same line", "(the previous message was repeated 2 more times)"]
