"""Stage 1's optimiser: Adam (Kingma & Ba 2015) written on torch's multi-tensor
("foreach") kernels, without ``torch.optim``'s machinery.

Why hand-written. ``torch.optim.Adam`` spends more time in Python than in arithmetic on the
small networks here: each ``step()`` groups the tensors by device and dtype, reads its hooks
and flags and, on its first call, imports ``torch._dynamo`` (about 1.3 s per process: the
optimiser's methods are wrapped by ``torch._disable_dynamo``). :class:`Adam` issues the
same kernels in the same order as ``torch.optim.Adam(foreach=True)`` with the default
``capturable=False`` (``torch/optim/adam.py::_multi_tensor_adam``), so the trained weights
are bit-identical to torch's, with either of its CPU paths
(``tests/models/test_adam.py``). ``scripts/bench_train.py --threads 1`` times a
subject's whole training both ways in the same run (medians of 3, one core): NLMap 0.54 ->
0.37 s, 4HNN 0.41 -> 0.33 s, LSTM 2.21 -> 2.13 s, CNN-LSTM 2.88 -> 2.80 s.

Only what stage 1 uses is supported: L2 weight decay added to the gradient (Adam's
``weight_decay``, not AdamW's), no AMSGrad, no ``maximize``, dense real tensors on one
device.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch


class Adam:
    """Adam with torch's update rule and defaults (``betas=(0.9, 0.999)``, ``eps=1e-8``).

    The update of step k (1-based), for gradient g of parameter p::

        g   <- g + weight_decay * p                     (when weight_decay != 0)
        m   <- lerp(m, g, 1 - beta1)
        v   <- beta2 * v + (1 - beta2) * g * g
        p   <- p - lr / (1 - beta1^k) * m / (sqrt(v) / sqrt(1 - beta2^k) + eps)

    Parameters whose ``grad`` is None at a step are skipped, as torch does.
    """

    def __init__(self, params: Iterable[torch.Tensor], lr: float = 1e-3,
                 betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8,
                 weight_decay: float = 0.0):
        self.params = [p for p in params if p.requires_grad]
        if not self.params:
            raise ValueError("Adam needs at least one parameter that requires grad")
        if any(p.is_sparse or p.is_complex() for p in self.params):
            raise ValueError("Adam here supports dense real parameters only")
        self.lr, self.eps, self.weight_decay = float(lr), float(eps), float(weight_decay)
        self.beta1, self.beta2 = float(betas[0]), float(betas[1])
        # per parameter: first and second moments and its step count (torch counts per
        # parameter: a parameter without a gradient at a step does not advance)
        self.exp_avg = [torch.zeros_like(p, memory_format=torch.preserve_format)
                        for p in self.params]
        self.exp_avg_sq = [torch.zeros_like(p, memory_format=torch.preserve_format)
                           for p in self.params]
        self.steps = [0] * len(self.params)

    def zero_grad(self) -> None:
        """Drop the gradients (torch's default ``set_to_none=True``)."""
        for p in self.params:
            p.grad = None

    @torch.no_grad()
    def step(self) -> None:
        idx = [i for i, p in enumerate(self.params) if p.grad is not None]
        if not idx:
            return
        if len(idx) == len(self.params):
            params, m, v = self.params, self.exp_avg, self.exp_avg_sq
        else:
            params = [self.params[i] for i in idx]
            m = [self.exp_avg[i] for i in idx]
            v = [self.exp_avg_sq[i] for i in idx]
        # every p in params has a gradient (idx above): the filter only narrows the type
        grads: list[torch.Tensor] | tuple[torch.Tensor, ...] = [
            g for p in params if (g := p.grad) is not None]
        for i in idx:
            self.steps[i] += 1
        b1, b2 = self.beta1, self.beta2
        if self.weight_decay != 0:
            grads = torch._foreach_add(grads, params, alpha=self.weight_decay)
        torch._foreach_lerp_(m, grads, 1 - b1)
        torch._foreach_mul_(v, b2)
        torch._foreach_addcmul_(v, grads, grads, 1 - b2)
        # torch keeps the count in a float32 tensor and reads it back with .item(): the
        # same number for any count below 2**24
        ks = [float(self.steps[i]) for i in idx]
        step_size = [(self.lr / (1 - b1 ** k)) * -1 for k in ks]
        bc2_sqrt = [(1 - b2 ** k) ** 0.5 for k in ks]
        denom = torch._foreach_sqrt(v)
        torch._foreach_div_(denom, bc2_sqrt)
        torch._foreach_add_(denom, self.eps)
        torch._foreach_addcdiv_(params, m, denom, step_size)
