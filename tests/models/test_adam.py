"""Stage 1's hand-written Adam against torch's (bit for bit), and what it saves."""

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import torch

import emgdz.models.train as train
from emgdz.models import model_config, train_model
from emgdz.models.adam import Adam
from emgdz.models.families import FAMILIES
from emgdz.models.nets import FEATURES, TorqueModel
from tests.models.test_train import synthetic_trials


def _train(family, make_opt, *, steps=40, weight_decay=0.0, drop_grad_every=0):
    """``steps`` Adam steps of a family's network on random data; the flat parameters.
    ``drop_grad_every``: every k-th step the head has no gradient (torch skips it)."""
    torch.manual_seed(0)
    seq = family in ("lstm", "cnn_lstm")
    net = TorqueModel(FEATURES[family](8, hidden=16), 2)
    torch.nn.init.normal_(net.head.weight, std=0.1)
    g = torch.Generator().manual_seed(1)
    X = torch.rand((512, 10, 8) if seq else (512, 8), generator=g)
    Y = torch.randn(512, 2, generator=g)
    opt = make_opt(net.parameters(), lr=3e-3, weight_decay=weight_decay)
    for k in range(steps):
        idx = torch.randint(0, 512, (64,), generator=g)
        opt.zero_grad()
        torch.nn.functional.mse_loss(net(X[idx]), Y[idx]).backward()
        if drop_grad_every and k % drop_grad_every == 0:
            net.head.weight.grad = None
        opt.step()
    return torch.cat([p.detach().flatten() for p in net.parameters()])


def _torch_adam(foreach):
    return lambda params, **kw: torch.optim.Adam(params, foreach=foreach, **kw)


@pytest.mark.parametrize("family", ["nlmap", "4hnn", "lstm", "cnn_lstm"])
@pytest.mark.parametrize("weight_decay", [0.0, 1e-2])
def test_same_weights_as_torch_adam_bit_for_bit(family, weight_decay):
    ours = _train(family, Adam, weight_decay=weight_decay)
    for foreach in (True, False):          # torch's multi-tensor and one-tensor CPU paths
        theirs = _train(family, _torch_adam(foreach), weight_decay=weight_decay)
        assert torch.equal(ours, theirs), (family, weight_decay, foreach)
    assert not torch.equal(ours, _train(family, Adam, weight_decay=weight_decay, steps=39))


def test_a_parameter_without_gradient_is_skipped_as_torch_does():
    ours = _train("4hnn", Adam, drop_grad_every=3)
    theirs = _train("4hnn", _torch_adam(True), drop_grad_every=3)
    assert torch.equal(ours, theirs)
    assert not torch.equal(ours, _train("4hnn", Adam))


def test_adam_refuses_what_it_does_not_implement():
    with pytest.raises(ValueError, match="at least one parameter"):
        Adam([torch.zeros(2)])
    with pytest.raises(ValueError, match="dense real"):
        Adam([torch.zeros(2, dtype=torch.complex64, requires_grad=True)])


@pytest.mark.parametrize("name", ["4hnn", "lstm", "cnn_lstm"])
def test_stage1_trains_the_weights_torch_optim_would(name, monkeypatch):
    trials = synthetic_trials(n=400)
    cfg = model_config(name, max_epochs=4, patience=2)
    runs = {}
    for label, opt in (("ours", Adam), ("torch", _torch_adam(True))):
        monkeypatch.setattr(train, "OPTIMIZER", opt)
        m = train_model(trials[:2], model=cfg, random_state=3)
        runs[label] = (m.net.state_dict(), m.coef, m.info["epochs"])
    (sa, ca, ea), (sb, cb, eb) = runs["ours"], runs["torch"]
    assert ea == eb > 0 and sa.keys() == sb.keys()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    np.testing.assert_array_equal(ca, cb)


def test_mvlr_skips_stage1_without_changing_the_bounded_heads(monkeypatch):
    """h has no parameters: stage 2 refits the head from a = 0 whatever stage 1 left."""
    trials = synthetic_trials(n=400)
    cfg = model_config("mvlr", max_epochs=6, patience=2)
    skipped = train_model(trials[:2], model=cfg, random_state=0)
    assert skipped.info["epochs"] == 0
    monkeypatch.setitem(FAMILIES, "mvlr", replace(FAMILIES["mvlr"], stage1=True))
    trained = train_model(trials[:2], model=cfg, random_state=0)
    assert trained.info["epochs"] > 0
    assert not torch.equal(trained.net.head.weight, skipped.net.head.weight)
    np.testing.assert_array_equal(skipped.coef, trained.coef)
    np.testing.assert_array_equal(skipped.l_b_star, trained.l_b_star)
    assert [b.k_star for b in skipped.bounds] == [b.k_star for b in trained.bounds]


def test_training_does_not_import_torch_dynamo():
    """torch.optim imports torch._dynamo (about 1.3 s) at its first optimiser; stage 1
    does not use torch.optim, so a worker need not preload it."""
    code = (
        "import sys, numpy as np\n"
        "from emgdz.models import model_config\n"
        "from emgdz.models.train import fit_arrays\n"
        "rng = np.random.default_rng(0)\n"
        "X = rng.random((300, 8)); Y = X @ rng.normal(size=(8, 2))\n"
        "for fam in ('nlmap', '4hnn'):\n"
        "    fit_arrays(X, Y, model=model_config(fam, max_epochs=2), muscles=list('abcdefgh'),"
        " joints=['s', 'e'], fs=100.0, n_val=100)\n"
        "assert 'torch' in sys.modules\n"
        "print('torch._dynamo' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"
