"""Fault injection, checkpoint / sweep-result / real-time half (issue 9).

Table-driven: every named case is one test id. Checkpoint tamperings go through the CLI
(``emgdz predict``): exit 1, one line on stderr naming the file and the field, no
traceback, no output file. Sweep tamperings: the job is recomputed with a warning and the
result equals a fresh run. Real-time faults: counted, bounded queues, τ_r within limits,
re-arm once fresh data has flowed for the hold time.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from emgdz.cli.app import app
from tests.conftest import simulate_cli

runner = CliRunner()


# --- shared tiny data and runs -----------------------------------------------------------
@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """One simulated subject, 3 trials of 8 s (learnable: the heads are not all zero)."""
    root = tmp_path_factory.mktemp("faults") / "ds"
    simulate_cli(root, "--subjects", "1", "--trials", "3", "--duration", "8", "--seed", "5")
    return root


@pytest.fixture(scope="module")
def runs(data, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    paths = {}
    for model in ("mvlr", "4hnn"):
        res = runner.invoke(app, ["-q", "train", "--data", str(data), "--subject", "S1",
                                  "--model", model, "--train-trials", "2", "--out",
                                  str(out / model), "--json"])
        assert res.exit_code == 0, res.output
        paths[model] = Path(json.loads(res.stdout)["run"])
    return paths


# --- checkpoint tamperings ---------------------------------------------------------------
def _meta(folder: Path) -> dict:
    return json.loads((folder / "model.json").read_text())


def _put_meta(folder: Path, meta: dict) -> None:
    (folder / "model.json").write_text(json.dumps(meta, indent=2))


def _edit(fn):
    """A tampering of model.json only."""
    def apply(folder: Path) -> None:
        meta = _meta(folder)
        fn(meta)
        _put_meta(folder, meta)
    return apply


def _bytes(fn):
    """A tampering of the bytes of model.safetensors only (model.json keeps its SHA)."""
    def apply(folder: Path) -> None:
        p = folder / "model.safetensors"
        p.write_bytes(fn(p.read_bytes()))
    return apply


def _resign_bytes(fn):
    """Replace the weights' bytes and update the SHA-256 in model.json: a consistent pair
    from another tool, so the checks behind the checksum are the ones exercised."""
    def apply(folder: Path) -> None:
        p = folder / "model.safetensors"
        blob = fn(p.read_bytes())
        p.write_bytes(blob)
        meta = _meta(folder)
        meta["weights_sha256"] = hashlib.sha256(blob).hexdigest()
        _put_meta(folder, meta)
    return apply


def _resign_tensors(fn):
    """Rewrite the tensors (keeping the header metadata) and re-sign."""
    def blob_of(raw: bytes) -> bytes:
        from safetensors.torch import load, save

        n = int.from_bytes(raw[:8], "little")
        md = json.loads(raw[8:8 + n])["__metadata__"]
        tensors = dict(load(raw))
        fn(tensors)
        return save(tensors, metadata=md)
    return _resign_bytes(blob_of)


def _flip(raw: bytes) -> bytes:
    b = bytearray(raw)
    for i in range(len(b) - 64, len(b) - 8):
        b[i] ^= 0x5A
    return bytes(b)


def _scale_coef(raw: bytes) -> bytes:
    from safetensors.torch import load, save

    n = int.from_bytes(raw[:8], "little")
    md = json.loads(raw[8:8 + n])["__metadata__"]
    t = dict(load(raw))
    t["bound.coef"] = t["bound.coef"] * 1e6
    return save(t, metadata=md)


def _nan_coef(t):
    t["bound.coef"] = t["bound.coef"].clone()
    t["bound.coef"][0, 0] = float("nan")


def _zero_std(t):
    t["input.std"] = t["input.std"] * 0.0


def _extra(t):
    import torch

    t["net.extra"] = torch.zeros(3)


def _shape(t):
    t["net.features.net.0.weight"] = t["net.features.net.0.weight"][:, :-1].contiguous()


def _dtype(t):
    t["bound.coef"] = t["bound.coef"].float()


def _set(path, value):
    def fn(meta):
        d = meta
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
    return fn


def _permute(meta):
    m = meta["muscles"]
    m[0], m[1] = m[1], m[0]


def _dup(meta):
    meta["muscles"][1] = meta["muscles"][0]


def _nan_lb(folder: Path) -> None:
    txt = (folder / "model.json").read_text()
    meta = _meta(folder)
    old = json.dumps(meta["bounds"][0]["l_b_star"])
    (folder / "model.json").write_text(txt.replace(f'"l_b_star": {old}', '"l_b_star": NaN',
                                                   1))


W, J = "model.safetensors", "model.json"
CKPT_CASES = {
    # name: (model, tampering, file named, field named)
    "weights_truncated": ("mvlr", _bytes(lambda b: b[: len(b) // 2]), W, "weights_sha256"),
    "weights_empty": ("mvlr", _bytes(lambda b: b""), W, "(file)"),
    "weights_pickle": ("mvlr", _bytes(lambda b: pickle.dumps({"w": [1.0] * 10})), W,
                       "weights_sha256"),
    "weights_flipped_bytes": ("4hnn", _bytes(_flip), W, "weights_sha256"),
    "weights_coef_x1e6": ("mvlr", _bytes(_scale_coef), W, "weights_sha256"),
    "weights_oversized": ("mvlr", _bytes(lambda b: b + b"\0" * (2 << 20)), W, "(file)"),
    "resigned_pickle": ("mvlr", _resign_bytes(lambda b: pickle.dumps(list(range(100)))), W,
                        "(header)"),
    "resigned_truncated": ("4hnn", _resign_bytes(lambda b: b[: len(b) - 100]), W,
                           "tensor "),
    "resigned_nan_coef": ("mvlr", _resign_tensors(_nan_coef), W, "tensor bound.coef"),
    "resigned_std_zero": ("4hnn", _resign_tensors(_zero_std), W, "tensor input.std"),
    "resigned_extra_tensor": ("mvlr", _resign_tensors(_extra), W, "tensor net.extra"),
    "resigned_missing_tensor": ("mvlr", _resign_tensors(lambda t: t.pop("input.std")), W,
                                "tensor input.std"),
    "resigned_wrong_shape": ("4hnn", _resign_tensors(_shape), W,
                             "tensor net.features.net.0.weight"),
    "resigned_wrong_dtype": ("mvlr", _resign_tensors(_dtype), W, "tensor bound.coef"),
    "json_hidden_1e9": ("4hnn", _edit(_set(["config", "hidden"], 10**9)), J,
                        "config.hidden"),
    "json_l_b_star_zero": ("mvlr", _edit(_set(["bounds", 0, "l_b_star"], 0.0)), J,
                           "l_b_star"),
    "json_l_b_star_1e9": ("mvlr", _edit(_set(["bounds", 1, "l_b_star"], 1e9)), J,
                          "l_b_star"),
    "json_l_b_star_nan": ("mvlr", _nan_lb, J, "l_b_star"),
    "json_l_b_star_edited_in_range": ("mvlr", _edit(_set(["bounds", 0, "l_b_star"], 3.0)), J,
                                      "bounds"),
    "json_t_dz_inconsistent": ("mvlr", _edit(_set(["bounds", 0, "t_dz"], 99.0)), J, "t_dz"),
    "json_delay_100s": ("mvlr", _edit(_set(["config", "delay"], 100.0)), J, "config.delay"),
    "json_delay_samples": ("mvlr", _edit(_set(["delay_samples"], 3)), J, "delay_samples"),
    "json_muscles_permuted": ("mvlr", _edit(_permute), J, "muscles"),
    "json_muscles_duplicated": ("mvlr", _edit(_dup), J, "muscles"),
    "json_std_zero": ("4hnn", _edit(lambda m: m["normalisation"]["std"].__setitem__(0, 0.0)),
                      J, "normalisation.std[0]"),
    "json_std_nan_null": ("4hnn", _edit(lambda m: m["normalisation"]["std"].__setitem__(
        2, None)), J, "normalisation.std[2]"),
    "json_unknown_family": ("mvlr", _edit(_set(["config", "family"], "transformer")), J,
                            "config.family"),
    "json_unknown_config_key": ("mvlr", _edit(_set(["config", "layers"], 99)), J, "config"),
    "json_n_features": ("4hnn", _edit(_set(["n_features"], 7)), J, "n_features"),
    "json_unknown_format": ("mvlr", _edit(_set(["format"], "emgdz-model/9")), J, "format"),
    "json_old_format_v1": ("mvlr", _edit(_set(["format"], "emgdz-model/1")), J, "format"),
    "json_no_checksum": ("mvlr", _edit(lambda m: m.pop("weights_sha256")), J,
                         "weights_sha256"),
    "json_truncated": ("mvlr", lambda f: (f / J).write_text((f / J).read_text()[:200]), J,
                       "(document)"),
    "json_empty": ("mvlr", lambda f: (f / J).write_text(""), J, "(file)"),
    "json_binary": ("mvlr", lambda f: (f / J).write_bytes(b"\xff\xfe\x00garbage"), J,
                    "(file)"),
    "json_not_object": ("mvlr", lambda f: (f / J).write_text("[1, 2]"), J, "(document)"),
}


def _predict(run: Path, data: Path, out: Path):
    return runner.invoke(app, ["predict", "--run", str(run), "--data", str(data), "--out",
                               str(out)])


def test_untampered_checkpoint_predicts(runs, data, tmp_path):
    for model, run in runs.items():
        res = _predict(run, data, tmp_path / f"{model}.csv")
        assert res.exit_code == 0, res.output
        assert (tmp_path / f"{model}.csv").is_file()


@pytest.mark.parametrize("case", sorted(CKPT_CASES))
def test_checkpoint_tampering_is_one_line_exit_1(case, runs, data, tmp_path):
    model, tamper, fname, field = CKPT_CASES[case]
    run = tmp_path / "run"
    shutil.copytree(runs[model], run)
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    tamper(run)
    assert before != {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    out = tmp_path / "pred.csv"
    res = _predict(run, data, out)
    assert res.exit_code == 1, (case, res.output)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert fname in lines[0] and field in lines[0], lines[0]
    assert "Traceback" not in res.output
    assert not out.exists() and not list(tmp_path.glob("*.tmp"))


# --- sweep results and resume ------------------------------------------------------------
def _sweep(data: Path, out: Path, **kw):
    from emgdz.experiments.guarantee import run_guarantee

    lg = logging.getLogger("emgdz")       # console handlers left by CliRunner calls write
    for h in [h for h in lg.handlers if getattr(h, "_emgdz_console", False)]:
        lg.removeHandler(h)                # to closed streams

    df, _ = run_guarantee(data, out, models=["mvlr"], subjects=["S1"], n_train=2, n_jobs=1,
                          **kw)
    return df.drop(columns=["train_seconds"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def sweep_base(data, tmp_path_factory):
    base = tmp_path_factory.mktemp("sweep")
    shutil.copytree(data, base / "ds")
    df = _sweep(base / "ds", base / "out")
    return base, df


def _job(out: Path) -> Path:
    (folder,) = (out / "jobs").iterdir()
    return folder


def _tamper_result(folder: Path) -> None:
    res = json.loads((folder / "result.json").read_text())
    res["rows"][0]["l_test"] = 0.001
    (folder / "result.json").write_text(json.dumps(res))


def _change_data(ds: Path) -> None:
    p = ds / "S1" / "MJ" / "T2" / "muscleTorque.csv"
    lines = p.read_text().splitlines()
    hdr, rows = lines[0], lines[1:]
    new = [",".join([r.split(",")[0]] + [f"{1.7 * float(v):.8g}" for v in r.split(",")[1:]])
           for r in rows]
    p.write_text("\n".join([hdr, *new]) + "\n")


SWEEP_CASES = {
    # name: (tampering of (job folder, dataset), extra run_guarantee args, warning text)
    "data_changed": (lambda f, ds: _change_data(ds), {}, "inputs changed"),
    "config_changed": (lambda f, ds: None, {"model_overrides": {"mvlr": {"delta": 0.1}}},
                       "inputs changed"),
    "sim_version_changed": ("SIM_VERSION", {}, "inputs changed"),
    "result_tampered_valid_json": (lambda f, ds: _tamper_result(f), {}, "checksum"),
    "result_truncated": (lambda f, ds: (f / "result.json").write_text(
        (f / "result.json").read_text()[:50]), {}, "unreadable"),
    "result_without_checksum": (lambda f, ds: (f / "result.json").write_text(json.dumps(
        {k: v for k, v in json.loads((f / "result.json").read_text()).items()
         if k != "checksum"})), {}, "no checksum"),
    "arrays_truncated": (lambda f, ds: (f / "arrays.npz").write_bytes(
        (f / "arrays.npz").read_bytes()[:100]), {}, "arrays.npz"),
    "arrays_missing": (lambda f, ds: (f / "arrays.npz").unlink(), {}, "arrays.npz"),
    "done_marker_missing": (lambda f, ds: (f / "done").unlink(), {}, "incomplete"),
}


@pytest.mark.parametrize("case", sorted(SWEEP_CASES))
def test_sweep_tampering_is_recomputed_with_a_warning(case, sweep_base, tmp_path, caplog,
                                                      monkeypatch):
    base, df0 = sweep_base
    ds, out = tmp_path / "ds", tmp_path / "out"
    shutil.copytree(base / "ds", ds)
    shutil.copytree(base / "out", out)
    folder = _job(out)
    stamp = (folder / "result.json").stat().st_mtime_ns
    tamper, kw, warning = SWEEP_CASES[case]
    if tamper == "SIM_VERSION":
        import emgdz.sim

        monkeypatch.setattr(emgdz.sim, "SIM_VERSION", emgdz.sim.SIM_VERSION + 100)
    else:
        tamper(folder, ds)
    with caplog.at_level(logging.WARNING, logger="emgdz"):
        df = _sweep(ds, out, **kw)
    assert any(warning in r.getMessage() and "recomputing" in r.getMessage()
               for r in caplog.records), [r.getMessage() for r in caplog.records]
    assert (folder / "result.json").stat().st_mtime_ns != stamp
    fresh = _sweep(ds, tmp_path / "fresh", **kw)        # the same inputs, from scratch
    import pandas as pd

    pd.testing.assert_frame_equal(df, fresh)
    if case == "data_changed":
        assert not np.allclose(df["l_test"], df0["l_test"])   # the old result was not kept


def test_sweep_untouched_is_reused_without_warning(sweep_base, tmp_path, caplog):
    base, df0 = sweep_base
    shutil.copytree(base / "ds", tmp_path / "ds")
    shutil.copytree(base / "out", tmp_path / "out")
    folder = _job(tmp_path / "out")
    stamp = (folder / "result.json").stat().st_mtime_ns
    with caplog.at_level(logging.WARNING, logger="emgdz"):
        df = _sweep(tmp_path / "ds", tmp_path / "out")
    assert not [r for r in caplog.records if "recomputing" in r.getMessage()]
    assert (folder / "result.json").stat().st_mtime_ns == stamp
    import pandas as pd

    pd.testing.assert_frame_equal(df, df0)


def test_load_arrays_refuses_a_tampered_file(sweep_base, tmp_path):
    from emgdz.experiments.guarantee import job_kind
    from emgdz.experiments.sweep import Job, load_arrays

    base, _ = sweep_base
    shutil.copytree(base / "out", tmp_path / "out")
    job = Job(job_kind("causal"), "S1", "mvlr", 0)
    assert {"tau_h", "tau_hat"} <= set(load_arrays(tmp_path / "out", job))
    p = _job(tmp_path / "out") / "arrays.npz"
    p.write_bytes(p.read_bytes()[:-10])
    with pytest.raises(ValueError, match="arrays.npz"):
        load_arrays(tmp_path / "out", job)


# --- real time ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def rt_models():
    from emgdz.models import model_config, train_model
    from tests.models.test_train import synthetic_trials

    trials = synthetic_trials()[:2]
    return {"4hnn": train_model(trials, model=model_config("4hnn", max_epochs=5)),
            "mvlr": train_model(trials, model=model_config("mvlr"))}


MVC = 0.8


def _raw(n_ticks: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = 2 * n_ticks + 400
    return MVC * rng.standard_normal((n, 8)) * (1 + 0.5 * np.sin(np.arange(n) / 900))[:, None]


def _drive(pipe, n_ticks, *, kind=None, t0=0, length=0, packet=10, raw=None, edit=None):
    """Run the pipeline for n_ticks (1 kHz) with packets of ``packet`` ms. ``kind``:
    'nan' (a NaN sample in every packet overlapping [t0, t0+length)), 'missing' (those
    packets lost) or 'tick_jump' (no tick in [t0, t0+length): the loop stalled).
    ``edit(k, chunk)`` may alter a packet. Returns gains, τ_r and the largest queue."""
    raw = _raw(n_ticks) if raw is None else raw
    gains = np.full(n_ticks, np.nan)
    taus = np.zeros((n_ticks, 2))
    pending = 0
    for k in range(n_ticks):
        if k % packet == 0:
            chunk = raw[2 * k: 2 * k + 2 * packet].copy()
            hit = kind is not None and k + packet > t0 and k < t0 + length
            if edit is not None:
                chunk = edit(k, chunk)
            if hit and kind == "nan":
                chunk[packet // 2, 3] = np.nan
            if not (hit and kind == "missing"):
                pipe.push_raw(chunk, 2 * k)
        if kind == "tick_jump" and t0 <= k < t0 + length:
            continue
        taus[k] = pipe.tick(k)
        gains[k] = pipe.watchdog.gain
        if k % 97 == 0:
            pending = max(pending, pipe.pending)
    return gains, taus, pending


def _pipe(model, modulation=None, **kw):
    from emgdz.control import Direct
    from emgdz.control.realtime import AssistPipeline

    return AssistPipeline(model, modulation or Direct(), mvc=np.full(8, MVC), **kw)


def _recovery_ticks(pipe, packet=10) -> int:
    """Bound on the time from the end of a fault to full assistance: filter settle and
    window, the model delay, the re-arm hold, the ramp, and one packet."""
    wd = pipe.watchdog
    return ((pipe.warmup + pipe.delay + wd.rearm_samples + 1) * pipe.ticks_per_sample
            + wd.ramp_ticks + packet)


T0 = 1000


@settings(max_examples=30, deadline=None)
@example(kind="nan", length=1)
@example(kind="nan", length=100)
@example(kind="nan", length=101)
@example(kind="nan", length=10000)
@example(kind="missing", length=1)
@example(kind="missing", length=100)
@example(kind="missing", length=101)
@example(kind="missing", length=10000)
@example(kind="tick_jump", length=1)
@example(kind="tick_jump", length=100)
@example(kind="tick_jump", length=101)
@example(kind="tick_jump", length=10000)
@given(kind=st.sampled_from(["nan", "missing", "tick_jump"]),
       length=st.one_of(st.integers(1, 200), st.integers(1, 10_000)))
def test_watchdog_rearms_after_any_fault_length(rt_models, kind, length):
    """Property: whatever the gap kind and length (1 ms - 10 s), once fresh finite data
    flows again the pipeline re-arms within the recovery bound; the fault is counted; the
    release queue stays bounded; τ_r stays finite."""
    pipe = _pipe(rt_models["4hnn"])
    rec = _recovery_ticks(pipe)
    n = T0 + length + rec + 100
    gains, taus, pending = _drive(pipe, n, kind=kind, t0=T0, length=length)
    assert gains[T0 - 1] == 1.0                               # armed before the fault
    assert np.all(gains[T0 + length + rec:] == 1.0), (kind, length)
    assert pipe.watchdog.armed and sum(pipe.fault_counts.values()) >= 1
    assert pending <= pipe._cap and np.isfinite(taus).all()


RT_CASES = ["nan_110ms", "nan_200ms", "gap_150ms", "gap_500ms", "tick_jump_300ms",
            "nan_10s"]


@pytest.mark.parametrize("case", RT_CASES)
def test_reported_losses_rearm(rt_models, case):
    """The losses of the issue (110/200 ms NaN, 150/500 ms gaps, a tick jump) and 10 s."""
    kind, ms = case.rsplit("_", 1)
    kind = {"gap": "missing"}.get(kind, kind)
    length = int(float(ms[:-2]) * 1000) if ms.endswith("0s") and "ms" not in ms else \
        int(ms[:-2])
    pipe = _pipe(rt_models["4hnn"])
    rec = _recovery_ticks(pipe)
    gains, _, pending = _drive(pipe, T0 + length + rec + 4000, kind=kind, t0=T0,
                               length=length)
    assert gains[T0 + length + rec:].min() == 1.0
    assert pending <= pipe._cap < 430                     # the old dict reached ~430
    assert pipe.watchdog.faults >= 1


@pytest.mark.parametrize("packet", [10, 80])
def test_stale_reaction_is_at_most_150ms(rt_models, packet):
    """Time from the newest valid raw sample to zero assistance, including the ramp."""
    pipe = _pipe(rt_models["4hnn"])
    stop = 2000
    raw = _raw(4000)
    gains, _, _ = _drive(pipe, 4000, kind="missing", t0=stop, length=10**6, packet=packet,
                         raw=raw)
    assert gains[stop - 1] == 1.0
    last_sample_ms = (2 * stop - 1) / 2.0                  # newest raw sample delivered
    zero = np.flatnonzero(gains[stop:] == 0.0)[0] + stop
    reaction = zero - last_sample_ms
    assert reaction <= 150.0, reaction
    assert pipe.fault_counts["stale"] == 1


def _spike(value, at=3000, ch=2):
    def edit(k, chunk):
        if k <= at < k + chunk.shape[0] // 2:
            chunk[2 * (at - k), ch] = value
        return chunk
    return edit


def _burst(k, chunk):
    """A 100-Hz square wave of 30 MVC for 300 ms: every raw sample within the raw limit
    (50 MVC), its envelope (~30 MVC) beyond the envelope limit (5 MVC)."""
    if 3000 <= k < 3300:
        t = (2 * k + np.arange(chunk.shape[0])) / 2000.0
        chunk = np.repeat((30.0 * MVC * np.sign(np.sin(2 * np.pi * 100 * t + 0.1)))[:, None],
                          8, axis=1)
    return chunk


@pytest.mark.parametrize("case", ["spike_1e6", "spike_1e300", "spike_neg_1e6",
                                  "envelope_burst"])
@pytest.mark.parametrize("model", ["mvlr", "4hnn"])
def test_implausible_values_fault_and_reset_the_filter(rt_models, case, model):
    """A finite spike (1e6, 1e300) or an implausible envelope is a fault that resets the
    filter: with a spike τ_r never exceeds what the clean run gives (the burst's envelopes
    below the limit are plausible and pass, up to τ̂ at 5 MVC); the state is not poisoned
    (the end of the run equals the clean run)."""
    n = 9000
    raw = _raw(n)
    edit = {"spike_1e6": _spike(1e6), "spike_1e300": _spike(1e300),
            "spike_neg_1e6": _spike(-1e6), "envelope_burst": _burst}[case]
    clean = _pipe(rt_models[model])
    _, tau_clean, _ = _drive(clean, n, raw=raw)
    pipe = _pipe(rt_models[model])
    gains, tau, _ = _drive(pipe, n, raw=raw, edit=edit)
    kind = "feature_range" if case == "envelope_burst" else "raw_range"
    assert pipe.fault_counts[kind] >= 1 and pipe.watchdog.faults >= 1
    if case == "envelope_burst":
        assert np.abs(tau).max() <= pipe.tau_limit
    else:
        assert np.abs(tau).max() <= np.abs(tau_clean).max() + 1e-9
    assert gains[-1] == 1.0
    np.testing.assert_allclose(tau[-500:], tau_clean[-500:], atol=1e-6)


@pytest.mark.parametrize("case", ["replayed", "duplicated", "out_of_order"])
def test_replayed_or_reordered_packets_are_faults(rt_models, case):
    from emgdz.control import Direct
    from emgdz.control.realtime import AssistPipeline

    pipe = AssistPipeline(rt_models["4hnn"], Direct(), mvc=np.full(8, MVC))
    raw = _raw(3000)
    gains = []
    for k in range(3000):
        if k % 10 == 0:
            if case == "out_of_order" and k in (1500, 1510):
                start = 2 * (3010 - k)            # 1510's packet, then 1500's
                pipe.push_raw(raw[start: start + 20], start)
            else:
                pipe.push_raw(raw[2 * k: 2 * k + 20], 2 * k)
            if case == "duplicated" and k == 1500:
                pipe.push_raw(raw[2 * k: 2 * k + 20], 2 * k)
            if case == "replayed" and k == 1500:
                pipe.push_raw(raw[1000: 1020], 1000)
        pipe.tick(k)
        gains.append(pipe.watchdog.gain)
    assert pipe.fault_counts["replay"] == 1
    assert pipe.watchdog.faults == 1 and gains[-1] == 1.0


def test_implausible_model_output_is_a_fault(rt_models):
    """|τ̂_h| beyond the torque plausibility limit (coefficients x1e6 in memory)."""
    import copy

    model = copy.deepcopy(rt_models["mvlr"])
    for b in model.bounds:
        b.coef = b.coef * 1e6
    model._numpy = None
    pipe = _pipe(model)
    gains, tau, _ = _drive(pipe, 3000)
    assert pipe.fault_counts["output"] > 0
    assert np.abs(tau).max() <= pipe.tau_limit and gains.max() == 0.0


def test_release_queue_is_bounded_and_drops_are_counted(rt_models):
    """A loop stalled for 10 s while packets keep arriving: the ring overwrites the oldest
    undelivered estimates (counted as 'dropped'), never grows."""
    pipe = _pipe(rt_models["4hnn"])
    _, _, pending = _drive(pipe, 13_000, kind="tick_jump", t0=1000, length=10_000)
    assert pending <= pipe._cap and pipe.fault_counts["dropped"] > 0
    assert pipe.fault_counts["tick_jump"] == 1 and pipe.watchdog.gain == 1.0


LIMIT_CASES = {
    "limiter_nan_slew": ("limiter", {"slew_limit": (float("nan"), 400.0)}, "slew_limit[0]"),
    "limiter_inf_slew": ("limiter", {"slew_limit": (400.0, float("inf"))}, "slew_limit[1]"),
    "limiter_negative_slew": ("limiter", {"slew_limit": (-1.0, 400.0)}, "slew_limit[0]"),
    "limiter_nan_torque": ("limiter", {"torque_limit": (float("nan"), 25.0)},
                           "torque_limit[0]"),
    "limiter_zero_torque": ("limiter", {"torque_limit": (40.0, 0.0)}, "torque_limit[1]"),
    "limiter_inf_torque": ("limiter", {"torque_limit": (float("inf"), 25.0)},
                           "torque_limit[0]"),
    "limiter_nan_dt": ("limiter", {"dt": float("nan")}, "dt"),
    "limiter_one_joint": ("limiter", {"torque_limit": (40.0,)}, "torque_limit"),
    "limiter_reset_nan": ("limiter_reset", {"last": (float("nan"), 0.0)}, "last"),
    "limiter_reset_beyond_limit": ("limiter_reset", {"last": (0.0, 1e3)}, "last"),
    "watchdog_nan_stale": ("watchdog", {"stale_after": float("nan")}, "stale_after"),
    "watchdog_inf_stale": ("watchdog", {"stale_after": float("inf")}, "stale_after"),
    "watchdog_negative_stale": ("watchdog", {"stale_after": -0.1}, "stale_after"),
    "watchdog_zero_ramp": ("watchdog", {"ramp_ticks": 0}, "ramp_ticks"),
    "watchdog_fractional_rearm": ("watchdog", {"rearm_samples": 1.5}, "rearm_samples"),
    "watchdog_nan_dt": ("watchdog", {"dt": float("nan")}, "dt"),
    "pipeline_nan_raw_limit": ("pipeline", {"raw_limit": float("nan")}, "raw_limit[0]"),
    "pipeline_bad_env_limits": ("pipeline", {"env_limits": (1.0, 0.5)}, "env_limits"),
    "pipeline_inf_tau_limit": ("pipeline", {"tau_limit": math.inf}, "tau_limit"),
}


@pytest.mark.parametrize("case", sorted(LIMIT_CASES))
def test_every_limit_is_validated_at_construction(rt_models, case):
    from emgdz.control.safety import CommandLimiter, Watchdog

    what, kw, name = LIMIT_CASES[case]
    with pytest.raises(ValueError, match=name.replace("[", r"\[").replace("]", r"\]")):
        if what == "limiter":
            CommandLimiter(**kw)
        elif what == "limiter_reset":
            CommandLimiter().reset(**kw)
        elif what == "watchdog":
            Watchdog(**kw)
        else:
            _pipe(rt_models["mvlr"], **kw)


@pytest.mark.parametrize("case", ["late_packets", "tick_backwards", "tick_repeated"])
def test_late_packets_and_bad_tick_clock_are_faults(rt_models, case):
    """Packets older than the model delay (their estimates are due before they arrive) and
    a control clock that goes back or repeats a tick: counted faults, τ_r finite, and the
    pipeline re-arms once the data and the clock are healthy again."""
    pipe = _pipe(rt_models["4hnn"])
    raw = _raw(4000)
    lag = 150                                    # ms: data delivered 150 ms after capture
    gains = []
    for k in range(4000):
        if k % 10 == 0:
            src = k
            if case == "late_packets" and 1000 <= k < 1000 + lag:
                src = None                       # the link stalls, then delivers late
            elif case == "late_packets" and 1000 + lag <= k < 1500 + lag:
                src = k - lag
            if src is not None:
                pipe.push_raw(raw[2 * src: 2 * src + 20], 2 * src)
        if case == "tick_backwards" and k == 1500:
            pipe.tick(k - 5)
        if case == "tick_repeated" and k == 1500:
            pipe.tick(k - 1)
        tau = pipe.tick(k)
        assert np.isfinite(tau).all()
        gains.append(pipe.watchdog.gain)
    assert pipe.fault_counts["replay"] == 0
    kind = {"late_packets": "late", "tick_backwards": "tick_jump",
            "tick_repeated": "tick_jump"}[case]
    assert pipe.fault_counts[kind] >= 1 and pipe.watchdog.faults >= 1
    assert gains[-1] == 1.0


def _odd_values_job(job, context):
    """A job whose result holds numpy scalars, NaN and inf (module level: picklable)."""
    return {"rows": [{"a": np.float32(np.nan), "b": np.float64(np.inf), "c": np.int64(3),
                      "d": [np.float64(-np.inf), 1.5]}],
            "arrays": {"x": np.arange(4.0)}}


def test_sweep_result_with_nan_and_numpy_scalars_is_reused(tmp_path, caplog):
    from emgdz.experiments.sweep import Job, run_jobs

    jobs = [Job("odd", "S1", "none", 0)]
    first = run_jobs(_odd_values_job, jobs, tmp_path, context={"k": 1})
    stamp = (tmp_path / "jobs" / jobs[0].key / "result.json").stat().st_mtime_ns
    with caplog.at_level(logging.WARNING, logger="emgdz"):
        again = run_jobs(_odd_values_job, jobs, tmp_path, context={"k": 1})
    assert not [r for r in caplog.records if "recomputing" in r.getMessage()]
    assert (tmp_path / "jobs" / jobs[0].key / "result.json").stat().st_mtime_ns == stamp
    assert again == first and first[0]["rows"][0]["a"] is None
