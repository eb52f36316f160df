"""Calibration statistics on tiny synthetic trials whose statistics are known in closed form."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy import signal

from emgdz._core.yamlcfg import packaged
from emgdz.data.schema import PAPER_MUSCLES, Trial
from emgdz.experiments import calibration as cal
from emgdz.report import markdown as rp
from emgdz.report.calibration import SECTION, calibration_section

FS = 100.0
IDX = {m: i for i, m in enumerate(PAPER_MUSCLES)}


def _drive_trial(drive: np.ndarray, tau: np.ndarray, *, name="T0", task="random_tracking",
                 fs=FS, q=None, dq=None) -> Trial:
    """A trial whose net drives (flexor minus extensor envelopes, per joint) are ``drive``
    (n, 2): the positive part goes to one flexor, the negative part to one extensor."""
    n = drive.shape[0]
    emg = np.full((n, len(PAPER_MUSCLES)), 0.05)
    for j, (flex, ext) in enumerate((("DELTAnt", "DELTPost"), ("BRA", "TRIMed"))):
        emg[:, IDX[flex]] += np.clip(drive[:, j], 0, None)
        emg[:, IDX[ext]] += np.clip(-drive[:, j], 0, None)
    t = np.arange(n) / fs
    q = np.zeros((n, 2)) + 1.0 if q is None else q
    dq = np.zeros((n, 2)) if dq is None else dq
    return Trial(emg=emg, q=q, dq=dq, tau=tau, time=t, fs=fs, name=name, task=task)


def _band_noise(n: int, seed: int, cutoff: float = 1.0, fs: float = FS) -> np.ndarray:
    rng = np.random.default_rng(seed)
    sos = signal.butter(4, cutoff, fs=fs, output="sos")
    x = signal.sosfiltfilt(sos, rng.standard_normal((n, 2)), axis=0)
    return x / x.std(axis=0)


@pytest.mark.parametrize("lag", [8, -5, 0])
def test_lead_recovers_an_integer_lag_pooled_over_trials(lag):
    trials = []
    for k in range(3):
        w = _band_noise(1200 + 40, seed=k)
        drive = w[20:-20]
        tau = 4.0 * w[20 - lag: w.shape[0] - 20 - lag]          # tau(t) = 4 drive(t - lag)
        trials.append(_drive_trial(drive, tau, name=f"T{k}"))
    for joint in ("shoulder_elv", "elbow_flexion"):
        out = cal.emg_torque_lead(trials, joint, max_lead=0.3)
        assert out["lead_s"] == pytest.approx(lag / FS, abs=1e-3)
        assert out["r_peak"] > 0.99


def test_lead_of_a_sine_torque_with_a_known_lead():
    """The brief's case: a sine torque, envelopes leading it by 70 ms."""
    t = np.arange(3000) / FS
    lead, f = 0.07, 0.4                     # s; Hz (period 2.5 s > 2 max_lead: one peak)
    drive = np.sin(2 * np.pi * f * (t + lead))[:, None].repeat(2, axis=1)
    tau = 6.0 * np.sin(2 * np.pi * f * t)[:, None].repeat(2, axis=1)
    tr = _drive_trial(drive, tau)
    for joint in ("shoulder_elv", "elbow_flexion"):
        assert cal.emg_torque_lead([tr], joint)["lead_s"] == pytest.approx(lead, abs=1e-3)


def test_sub_sample_lead_is_refined():
    """A 65-ms lead at 100 Hz is 6.5 samples: the integer argmax alone is 5 ms off; the
    parabolic refinement must land within 2 ms."""
    fine = 1000.0
    w = _band_noise(40000 + 400, seed=3, cutoff=1.0, fs=fine)
    drive_f, tau_f = w[200:-200], w[200 - 65: w.shape[0] - 200 - 65]
    drive, tau = drive_f[::10], tau_f[::10]
    tr = _drive_trial(drive, tau)
    est = cal.emg_torque_lead([tr], "elbow_flexion")["lead_s"]
    assert abs(est - 0.065) < 0.002


def test_xcorr_lead_validates_its_input():
    with pytest.raises(ValueError, match="fs"):
        cal.xcorr_lead([np.zeros(100)], [np.zeros(100)], 0.0)
    with pytest.raises(ValueError, match="shorter than"):
        cal.xcorr_lead([np.arange(30.0)], [np.arange(30.0)], FS, max_lead=0.3)
    with pytest.raises(ValueError, match="differ in length"):
        cal.xcorr_lead([np.arange(200.0)], [np.arange(199.0)], FS)
    flat = cal.xcorr_lead([np.ones(200)], [np.ones(200)], FS)
    assert np.isnan(flat["lead_s"])                     # no correlation defined: NaN, not 0


def test_lead_beyond_the_window_is_not_reported_as_the_edge(caplog):
    w = _band_noise(2000, seed=5)
    x, y = w[100:-100, 0], w[100 - 40: w.shape[0] - 100 - 40, 0]     # 0.4 s lead
    out = cal.xcorr_lead([x], [y], FS, max_lead=0.2)
    assert out["at_edge"] and np.isnan(out["lead_s"]) and "edge" in caplog.text
    assert cal.xcorr_lead([x], [y], FS, max_lead=0.5)["lead_s"] == pytest.approx(0.4, abs=1e-3)


def test_statistics_of_sines_match_closed_forms():
    n = 10000                                           # 100 s: 40 whole periods of 0.4 Hz
    t = np.arange(n) / FS
    w = 2 * np.pi * 0.4
    a_tau, b_q, off = np.array([7.0, 2.5]), np.array([0.6, 0.8]), np.array([1.0, 1.2])
    s = np.sin(w * t)[:, None]
    tau, q, dq = a_tau * s, off + b_q * s, b_q * w * np.cos(w * t)[:, None]
    tr = _drive_trial(np.zeros((n, 2)), tau, q=q, dq=dq)
    st = cal.input_statistics([tr]).set_index(["statistic", "target"]).simulated
    p95 = np.sin(0.45 * np.pi)                          # P(sin θ <= x) = 1/2 + asin(x)/π
    for j, joint in enumerate(("shoulder_elv", "elbow_flexion")):
        assert st["tau_mean_abs", joint] == pytest.approx(2 * a_tau[j] / np.pi, rel=2e-3)
        assert st["tau_p95", joint] == pytest.approx(a_tau[j] * p95, rel=2e-3)
        assert st["tau_p05", joint] == pytest.approx(-a_tau[j] * p95, rel=2e-3)
        assert st["tau_max", joint] == pytest.approx(a_tau[j], rel=1e-3)
        assert st["q_p05", joint] == pytest.approx(off[j] - b_q[j] * p95, rel=2e-3)
        assert st["q_span", joint] == pytest.approx(2 * b_q[j] * p95, rel=2e-3)
        assert st["dq_rms", joint] == pytest.approx(b_q[j] * w / np.sqrt(2), rel=2e-3)
        # P(|cos θ| <= x) = 2 asin(x)/π
        assert st["dq_abs_p95", joint] == pytest.approx(b_q[j] * w * np.sin(0.475 * np.pi),
                                                        rel=2e-3)
    assert st["emg_mean", "BRD"] == pytest.approx(0.05)              # constant envelope
    assert st["emg_p95", "TRILat"] == pytest.approx(0.05)
    assert st["duration_min_s", "all"] == pytest.approx(100.0)
    assert st["n_trials", "all"] == 1 and st["fs_hz", "all"] == FS


def _table_trial() -> Trial:
    n = 3000
    t = np.arange(n) / FS
    w = 2 * np.pi * 0.4
    s = np.sin(w * t)[:, None]
    tau = np.array([6.0, 3.0]) * s                    # mean |τ| 3.8 / 1.9 N·m: inside
    q = np.array([1.0, 3.0]) + 0.5 * s                # elbow p95 > 2.19 rad: outside
    dq = 0.5 * w * np.cos(w * t)[:, None].repeat(2, axis=1)
    drive = np.sin(w * (t + 0.06))[:, None].repeat(2, axis=1) * 0.2
    return _drive_trial(drive, tau, q=q, dq=dq)


def test_table_puts_each_statistic_beside_its_reference():
    df = cal.calibration_table([_table_trial()])
    assert list(df.columns) == list(cal.COLUMNS)
    assert df.source.str.len().min() > 10 and set(df.basis) <= set(cal.BASES)
    row = df.set_index(["statistic", "target"])
    assert row.loc[("tau_mean_abs", "shoulder_elv"), "within"] is True
    assert row.loc[("q_p95", "elbow_flexion"), "within"] is False
    assert row.loc[("tau_p95", "elbow_flexion"), "within"] is None     # no reference
    assert row.loc[("emg_lead_xcorr_s", "elbow_flexion"), "within"] is True
    assert row.loc[("fs_hz", "all"), "reference"] == "100"
    assert row.loc[("duration_min_s", "all"), "within"] is True        # 30 s
    assert row.loc[("emg_lead_fit_s", "both"), "simulated"] == pytest.approx(0.06, abs=0.011)


def test_sources_are_inputs_only_and_bounds_match_the_robot_config():
    able = yaml.safe_load(packaged("robot/able.yaml").read_text())
    for k, joint in enumerate(("shoulder_elv", "elbow_flexion")):
        r = cal.reference_for("q_p95", joint)
        assert (r.low, r.high) == (able["q_min"][k], able["q_max"][k])
        d = cal.reference_for("viscous_damping", joint)     # x0.5 to x2 of the setting
        assert (d.low, d.high) == (0.5 * able["viscous_mode_damping"][k],
                                   2.0 * able["viscous_mode_damping"][k])
    outcomes = ("P(M_a)", "PCI", "ISJ", "T_dz", "8.12", "5.76", "-8.9", "threshold")
    for r in cal.CALIBRATION_SOURCES:
        assert r.basis in cal.BASES and r.source
        assert not any(o in r.source for o in outcomes), (r.statistic, r.source)
        assert (r.low is None) == (r.high is None) or r.basis != "none"
    assert len(cal.sources_frame()) == len(cal.CALIBRATION_SOURCES)
    with pytest.raises(ValueError, match="no entry"):
        cal.reference_for("p_ma", "elbow_flexion")


def test_bad_input_names_the_trial_and_field():
    tr = _table_trial()
    with pytest.raises(ValueError, match="empty"):
        cal.input_statistics([])
    with pytest.raises(TypeError, match="Trial"):
        cal.input_statistics([np.zeros(3)])
    other = _drive_trial(np.zeros((400, 2)), np.zeros((400, 2)), name="T9", task="ptt")
    with pytest.raises(ValueError, match=r"trial T9: field 'task'"):
        cal.input_statistics([tr, other])
    slow = _drive_trial(np.zeros((400, 2)), np.zeros((400, 2)), name="T8", fs=50.0)
    with pytest.raises(ValueError, match=r"trial T8: field 'fs'"):
        cal.input_statistics([tr, slow])
    with pytest.raises(ValueError, match="kind"):
        cal.input_statistics([tr], kind="rms")
    with pytest.raises(ValueError, match="causal envelopes"):
        cal.input_statistics([tr], kind="causal")


def test_joint_without_its_muscles_gets_no_lead(caplog):
    n = 600
    tr = Trial(emg=np.full((n, 2), 0.1), q=np.ones((n, 2)), dq=np.zeros((n, 2)),
               tau=_band_noise(n, 1), time=np.arange(n) / FS, fs=FS, muscles=("PECT", "LATI"))
    st = cal.input_statistics([tr])
    assert "emg_lead_xcorr_s" not in set(st.statistic)
    assert "no EMG-to-torque lead" in caplog.text


def test_write_read_round_trip_and_report_section(tmp_path):
    df = cal.write_calibration([_table_trial()], tmp_path)
    back = cal.read_calibration(tmp_path / "tables" / "calibration.csv")
    assert list(back.within) == list(df.within)
    np.testing.assert_allclose(back.simulated, df.simulated, rtol=1e-12)
    rep = rp.Report()
    md = "\n".join(calibration_section({"run_path": str(tmp_path)}, rep))
    assert "## Simulator calibration" in md
    n_ref = int(df.within.map(lambda w: w is not None).sum())
    n_in = int(df.within.map(lambda w: w is True).sum())
    assert f"{n_in}/{n_ref} statistics with a reference lie inside it" in md
    q95 = df.set_index(["statistic", "target"]).simulated["q_p95", "elbow_flexion"]
    assert f"| q_p95 | elbow | rad | {q95:.3f} | [0, 2.19] | bound | **no** |" in md
    assert len(rep.differences) == 1 and "q_p95 (elbow)" in rep.differences[0]
    assert calibration_section({}, rp.Report()) == []          # nothing saved: no section
    from emgdz.evaluate import report_sections

    assert SECTION in report_sections("guarantee")           # listed by experiment 1


def test_read_calibration_rejects_bad_files(tmp_path):
    p = tmp_path / "calibration.csv"
    pd.DataFrame({"statistic": ["x"], "simulated": [1.0]}).to_csv(p, index=False)
    with pytest.raises(ValueError, match=r"calibration.csv: missing column"):
        cal.read_calibration(p)
    df = cal.calibration_table([_table_trial()])
    df.loc[0, "within"] = "maybe"
    df.to_csv(p, index=False)
    with pytest.raises(ValueError, match=r"field 'within' row 1"):
        cal.read_calibration(p)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        cal.read_calibration(tmp_path / "missing.csv")


def test_per_subject_spread_of_the_lead(caplog):
    """Two subjects whose EMG leads by 20 ms and 90 ms: the spread shows both, and only the
    second lies in the published band; the summary line is logged once, for all trials
    (the per-subject tables log theirs at DEBUG, not once per subject)."""
    trials = []
    for k, (subject, lag) in enumerate((("S1", 2), ("S2", 9))):
        for i in range(2):
            w = _band_noise(1200 + 40, seed=10 * k + i)
            tr = _drive_trial(w[20:-20], 3.0 * w[20 - lag: w.shape[0] - 20 - lag],
                              name=f"T{i}")
            tr.subject = subject
            trials.append(tr)
    with caplog.at_level("DEBUG", logger="emgdz"):
        df = cal.calibration_table(trials).set_index(["statistic", "target"])
    lines = [(r.levelname, r.getMessage()) for r in caplog.records
             if r.getMessage().startswith("calibration: ") and "statistics" in r.getMessage()]
    assert [lv for lv, _ in lines] == ["INFO", "DEBUG", "DEBUG"]
    assert lines[0][1].startswith("calibration: 4 trial(s)")
    row = df.loc[("emg_lead_xcorr_s", "elbow_flexion")]
    assert row.subject_min == pytest.approx(0.02, abs=1e-3)
    assert row.subject_max == pytest.approx(0.09, abs=1e-3)
    assert row.n_subjects == 2 and row.n_subjects_within == 1
    assert np.isnan(df.loc[("tau_p95", "elbow_flexion"), "n_subjects_within"])
    assert (df.envelope == "zero-phase").all()
    md = "\n".join(calibration_section({"calibration": df.reset_index()}, rp.Report()))
    assert "per subject (min–max)" in md and "| 1/2 |" in md and "2 subject(s)" in md


def test_sources_cite_only_what_a_reader_can_resolve():
    """The sources printed in the report cited "facts §1/§3", a document outside the
    repository: each now names the dataset, the paper, the literature or a repository
    path instead."""
    for ref in cal.CALIBRATION_SOURCES:
        assert "facts" not in ref.source, (ref.statistic, ref.source)


def test_isometric_rows_join_the_table_per_subject():
    """The isometric EMD rows: pooled and per subject, beside the published band; a
    subject without isometric trials counts as outside (NaN), not as missing."""
    rng = np.random.default_rng(3)
    n = 1500

    mj = []
    for sid in ("S1", "S2"):
        t = _drive_trial(_band_noise(n, 1 + len(mj)), _band_noise(n, 1 + len(mj)))
        t.subject = sid
        mj.append(t)
    lag = 8                                                       # 80 ms
    trials = []
    for sid, seed in (("S1", 10), ("S2", 11)):
        tau = _band_noise(n + lag, seed + int(rng.integers(100)))
        tr = _drive_trial(tau[lag:], tau[:n], task="isometric")  # drive leads by lag
        tr.subject = sid
        trials.append(tr)
    df = cal.calibration_table(mj, isometric=trials[:1])
    row = df[df.statistic == "emd_isometric_s"].iloc[0]
    assert row.simulated == pytest.approx(0.08, abs=0.005)
    assert row.basis == "published" and row.low == 0.03 and row.high == 0.12
    assert row.n_subjects == 2 and row.n_subjects_within == 1    # S2 has no isometric trial
    df = cal.calibration_table(mj, isometric=trials)
    assert df[df.statistic == "emd_isometric_s"].iloc[0].n_subjects_within == 2
    assert "emd_isometric_s" not in set(cal.calibration_table(mj).statistic)
    with pytest.raises(ValueError, match="isometric"):
        cal.calibration_table(mj, isometric=mj)


def test_damping_rows_show_the_setting_beside_its_stated_range():
    tr = _drive_trial(_band_noise(1500, 1), _band_noise(1500, 2))
    df = cal.calibration_table([tr], damping=(5.0, 4.0)).set_index(["statistic", "target"])
    assert df.loc[("viscous_damping", "elbow_flexion"), "simulated"] == 4.0
    assert df.loc[("viscous_damping", "shoulder_elv"), "within"]
    assert df.loc[("viscous_damping", "shoulder_elv"), "basis"] == "assumption"
    out = cal.calibration_table([tr], damping=(30.0, 4.0)).set_index(["statistic", "target"])
    assert not out.loc[("viscous_damping", "shoulder_elv"), "within"]
