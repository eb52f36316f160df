"""The human body models are kept in the user cache: a cached model equals a fresh build,
and a broken cache file is rebuilt."""

import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("example_robot_data")

from emgdz.sim import arm  # noqa: E402


def _fresh(height, weight):
    from example_robot_data.robots_loader import HumanLoader

    return HumanLoader(height=height, weight=weight).robot.model


def test_a_cached_human_equals_a_fresh_build_and_a_broken_file_is_rebuilt(tmp_path,
                                                                          monkeypatch):
    monkeypatch.setenv("EMGDZ_CACHE_DIR", str(tmp_path))
    arm._human_full.cache_clear()
    h, w = 1.6634, 61.25
    path = arm._human_cache_file(h, w)
    assert not path.exists()
    built = arm._human_full(h, w)
    assert path.is_file() and path.is_relative_to(tmp_path)
    arm._human_full.cache_clear()
    loaded = arm._human_full(h, w)            # from the file this time
    assert loaded is not built
    assert loaded == built == _fresh(h, w)
    import pinocchio as pin

    empty = pin.serialization.StreamBuffer()
    pin.Model().saveToBinary(empty)             # a valid archive of a model with no arm
    for junk in (b"not an archive", bytes(empty.tobytes())):
        path.write_bytes(junk)
        arm._human_full.cache_clear()
        assert arm._human_full(h, w) == built
        assert arm._human_full.cache_info().currsize == 1
        assert path.read_bytes() != junk          # rewritten with the built model
    arm._human_full.cache_clear()


def test_an_unwritable_cache_only_costs_the_build(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("EMGDZ_CACHE_DIR", str(blocker))     # a file: no folder under it
    arm._human_full.cache_clear()
    assert arm._human_full(1.7, 70.0) == _fresh(1.7, 70.0)
    arm._human_full.cache_clear()
