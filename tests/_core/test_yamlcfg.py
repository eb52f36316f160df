import pytest

from emgdz._core.yamlcfg import from_dict, load_yaml, packaged
from emgdz.models.config import ModelConfig, model_config
from emgdz.sim.subject import AbleConfig, load_able_config


def test_packaged_configs_load():
    able = load_able_config()
    assert able.upper_length == 0.30 and able.fore_mass == 1.541        # facts §5
    assert isinstance(able.torque_sensor_noise, float)
    assert model_config("4hnn").hidden == 32 and model_config("CNN-LSTM").family == "cnn_lstm"


def test_unknown_and_missing_keys_raise(tmp_path):
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['hiden'\]"):
        from_dict(ModelConfig, {"hiden": 3})
    p = tmp_path / "able.yaml"
    p.write_text(packaged("robot/able.yaml").read_text().replace("fore_mass:", "fore_mas:"))
    with pytest.raises(ValueError, match="unknown key"):
        load_yaml(AbleConfig, p)
    p.write_text("upper_length: 0.3\n")
    with pytest.raises(ValueError, match="missing key"):
        load_yaml(AbleConfig, p)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_yaml(AbleConfig, tmp_path / "nope.yaml")
