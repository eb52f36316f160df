import numpy as np
import pytest
from scipy import stats

from emgdz.emg import envelope
from emgdz.sim.arm import human_arm_model, model_geometry
from emgdz.sim.emg_synth import crosstalk_matrix, synthesize
from emgdz.sim.tasks import TASKS, TaskSettings, make_task


@pytest.fixture(scope="module")
def geom():
    return model_geometry(human_arm_model())


@pytest.mark.parametrize("name", sorted(TASKS))
def test_tasks_stay_inside_able_ranges(geom, name):
    ref = make_task(name, geom, np.random.default_rng(0))
    i0, i1 = ref.crop
    assert ref.q.shape == ref.dq.shape == (ref.n, 2)
    assert (ref.q[:, 0] > -0.16).all() and (ref.q[:, 0] < 2.25).all()
    assert (ref.q[:, 1] > 0.0).all() and (ref.q[:, 1] < 2.19).all()
    assert 0 < i0 < i1 <= ref.n
    if name == "random_tracking":
        assert (i1 - i0) / ref.fs == pytest.approx(30.0)


def test_loads_attach_and_detach(geom):
    assert make_task("ltt", geom, np.random.default_rng(0)).load.min() == 1.5
    pp = make_task("pp", geom, np.random.default_rng(0))
    steps = np.diff((pp.load > 0).astype(int))
    assert (steps == 1).sum() == 10 and (steps == -1).sum() == 10   # 5 x (down and back)
    assert len(pp.events["picks"]) == 10
    assert make_task("ptt", geom, np.random.default_rng(0)).load.max() == 0


def test_unknown_task_suggests():
    with pytest.raises(ValueError, match="did you mean 'ptt'"):
        make_task("pt", None, np.random.default_rng(0))


def test_random_tracking_is_band_limited(geom):
    ref = make_task("random_tracking", geom, np.random.default_rng(1),
                    TaskSettings(duration=60.0))
    q = ref.q[ref.crop[0]:ref.crop[1], 0]
    f = np.fft.rfftfreq(q.size, 1 / ref.fs)
    p = np.abs(np.fft.rfft((q - q.mean()) * np.hanning(q.size))) ** 2
    assert p[f > 2.0].sum() / p.sum() < 1e-3


def test_emg_is_super_gaussian_at_low_force_and_tracks_drive():
    rng = np.random.default_rng(0)
    n = 20000
    gains = np.ones(8)
    for level, heavy in ((0.05, True), (0.9, False)):
        u = np.zeros((n, 10))
        u[:, :8] = level
        raw = synthesize(u, 1000.0, gains, np.zeros(8), rng)
        k = stats.kurtosis(raw[:, 0])        # excess kurtosis, 0 for Gaussian
        assert (k > 1.0) if heavy else (abs(k) < 0.5)
    u = np.zeros((n, 10))
    u[:, 0] = np.linspace(0, 1, n)
    env = envelope(synthesize(u, 1000.0, gains, np.zeros(8), rng), 2000.0)[:, 0]
    assert stats.spearmanr(env[50:-50], u[::10, 0][50:len(env) - 50]).statistic > 0.95
    X = crosstalk_matrix()
    assert X.shape == (8, 10) and np.allclose(np.diag(X[:, :8]), 1.0)
