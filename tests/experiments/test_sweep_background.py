"""Background sweeps (sweep.Background + after_submitted): an independent sweep queued
behind the first one on the shared pool gives the results it gives alone; without a shared
pool it runs in the caller's thread; its error reaches the caller."""

from __future__ import annotations

import threading

import pytest

from emgdz.experiments.sweep import Background, Job, after_submitted, process_pool, run_jobs


def _slow_job(job, context):
    import os
    import time

    t0 = time.time()
    time.sleep(context.get("sleep", 0.1))
    return {"value": int(job.subject[1:]) * 10 + len(job.model), "pid": os.getpid(),
            "start": t0, "end": time.time()}


def _sweep(out, n, name="m", sleep=0.1):
    jobs = [Job("bg", f"S{i}", name) for i in range(n)]
    return run_jobs(_slow_job, jobs, out, n_jobs=2, context={"sleep": sleep})


def _values(res):
    return [r["value"] for r in res]


def test_background_sweep_runs_beside_the_first_and_gives_its_results(tmp_path):
    alone = _sweep(tmp_path / "alone", 3, "second")
    threads = []
    with process_pool(2):
        bg = Background(lambda: (threads.append(threading.current_thread().name),
                                 _sweep(tmp_path / "bg", 3, "second"))[1])
        with after_submitted(bg.start):
            first = _sweep(tmp_path / "first", 4, "first", sleep=0.3)
        assert bg.started
        second = bg.result()
    assert _values(second) == _values(alone)
    assert threads and threads[0] != threading.main_thread().name   # ran in its thread
    # queued behind the first sweep's tasks, and done on the same two workers before the
    # first sweep's last task ended (one pool, no idle worker in between)
    assert min(r["start"] for r in second) >= min(r["start"] for r in first)
    assert min(r["start"] for r in second) < max(r["end"] for r in first)
    assert len({r["pid"] for r in first + second}) <= 2


def test_without_a_shared_pool_it_runs_in_the_callers_thread(tmp_path):
    names = []
    bg = Background(lambda: names.append(threading.current_thread().name) or 7)
    with after_submitted(bg.start):
        _sweep(tmp_path / "a", 2)                    # a pool of its own: no callback
    assert not bg.started
    assert bg.result() == 7 and names == [threading.main_thread().name]


def test_the_callback_runs_once_and_is_removed_with_the_block(tmp_path):
    calls = []
    with process_pool(2):
        with after_submitted(calls.append):
            _sweep(tmp_path / "a", 2)
            _sweep(tmp_path / "b", 2)                # the second sweep: no second call
        assert len(calls) == 1
        with after_submitted(calls.append):
            pass                                     # no sweep in the block
        _sweep(tmp_path / "c", 2)                    # after it: removed, not called
    assert len(calls) == 1


def test_an_error_in_the_background_reaches_the_caller(tmp_path):
    def boom():
        raise ValueError("background sweep failed")

    with process_pool(2):
        bg = Background(boom)
        with after_submitted(bg.start):
            _sweep(tmp_path / "a", 2)
        with pytest.raises(ValueError, match="background sweep failed"):
            bg.result()


def _failing_job(job, context):
    raise RuntimeError(f"job {job.subject} failed")


def test_an_error_of_the_first_sweep_cancels_the_jobs_queued_behind_it(tmp_path):
    """The first sweep's error reaches the caller without waiting for the background
    sweep's queued jobs (they are cancelled; at most the ones running finish)."""
    queued = 8
    bg = Background(lambda: _sweep(tmp_path / "bg", queued, "second", sleep=0.5))
    with pytest.raises(RuntimeError, match="job S0 failed"):
        with process_pool(2):
            with after_submitted(bg.start):
                run_jobs(_failing_job, [Job("fail", "S0", "m")], tmp_path / "first",
                         n_jobs=2)
    from concurrent.futures import CancelledError

    done = list((tmp_path / "bg" / "jobs").glob("*/result.json"))
    assert len(done) < queued
    # the background sweep saw its queued jobs cancelled (or, had it come to submit after
    # the shutdown, was refused)
    with pytest.raises((CancelledError, RuntimeError)):
        bg.result()
