"""Tests of the K-FAC optimizer against an explicit dense reference.

The reference builds the Kronecker factors by hand from per-sample gradients, forms the dense damped Fisher
block ``kron(A, G) + damping * I`` (column-major ``vec``: ``vec(V) = V.T.reshape(-1)``) and solves it directly.
"""

from __future__ import annotations

import copy
import io
import math
import re
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

import pytest
import torch
from torch import nn

from sb3_magail.common.kfac import KFAC

N_IN, N_HIDDEN, N_OUT, BATCH = 4, 8, 3, 16


def make_mlp(seed: int = 0, dtype: torch.dtype = torch.float64) -> nn.Sequential:
    torch.manual_seed(seed)
    return nn.Sequential(nn.Linear(N_IN, N_HIDDEN), nn.Tanh(), nn.Linear(N_HIDDEN, N_OUT)).to(dtype)


def make_data(seed: int = 1, dtype: torch.dtype = torch.float64, batch: int = BATCH) -> tuple[torch.Tensor, ...]:
    generator = torch.Generator().manual_seed(seed)
    x_BI = torch.randn(batch, N_IN, generator=generator, dtype=dtype)
    y_BO = torch.randn(batch, N_OUT, generator=generator, dtype=dtype)
    noise_BO = torch.randn(batch, N_OUT, generator=generator, dtype=dtype)
    return x_BI, y_BO, noise_BO


def fisher_loss_of(out_BO: torch.Tensor, noise_BO: torch.Tensor) -> torch.Tensor:
    """Sampled Fisher loss of a unit-variance Gaussian output: targets drawn from the model's own prediction."""
    sampled_BO = out_BO.detach() + noise_BO
    return 0.5 * ((out_BO - sampled_BO) ** 2).sum(-1).mean()


def real_loss_of(out_BO: torch.Tensor, y_BO: torch.Tensor) -> torch.Tensor:
    return 0.5 * ((out_BO - y_BO) ** 2).sum(-1).mean()


def stats_and_grad(opt: KFAC, model: nn.Module, x_BI, y_BO, noise_BO) -> None:
    """One MACK-style update preparation: stats step on the Fisher loss, then the real gradient."""
    out_BO = model(x_BI)
    with opt.accumulate_stats():
        fisher_loss_of(out_BO, noise_BO).backward(retain_graph=True)
    opt.zero_grad()
    real_loss_of(out_BO, y_BO).backward()


def reference_factors(model: nn.Sequential, x_BI, noise_BO) -> dict[str, tuple[torch.Tensor, torch.Tensor]]:
    """A = mean_b [a_b; 1][a_b; 1]^T, G = mean_b g_b g_b^T with g_b the gradient of the *per-sample* loss.

    Computed from an explicit forward pass, without hooks.
    """
    lin1, lin2 = model[0], model[2]
    s1_BH = x_BI @ lin1.weight.T + lin1.bias
    s1_BH.retain_grad()
    h1_BH = torch.tanh(s1_BH)
    s2_BO = h1_BH @ lin2.weight.T + lin2.bias
    s2_BO.retain_grad()
    sampled_BO = s2_BO.detach() + noise_BO
    per_sample_B = 0.5 * ((s2_BO - sampled_BO) ** 2).sum(-1)
    per_sample_B.sum().backward()  # row b of s.grad is d loss_b / d s_b
    factors = {}
    for name, a_BI, s_BO in (("0", x_BI, s1_BH), ("2", h1_BH.detach(), s2_BO)):
        a_BI = torch.cat([a_BI, torch.ones(a_BI.shape[0], 1, dtype=a_BI.dtype)], dim=1).double()
        g_BO = s_BO.grad.double()
        A = torch.einsum("bi,bj->ij", a_BI, a_BI) / a_BI.shape[0]
        G = torch.einsum("bi,bj->ij", g_BO, g_BO) / g_BO.shape[0]
        factors[name] = (A, G)
    model.zero_grad()
    return factors


def dense_natural_gradient(A: torch.Tensor, G: torch.Tensor, V_OI: torch.Tensor, damping: float) -> torch.Tensor:
    """(A ⊗ G + damping I)^{-1} vec(V) with column-major vec, returned as a matrix shaped like V."""
    n_out, n_in = V_OI.shape
    F = torch.kron(A, G) + damping * torch.eye(n_in * n_out, dtype=torch.float64)
    v = V_OI.double().T.reshape(-1)
    return torch.linalg.solve(F, v).reshape(n_in, n_out).T


def weight_and_bias(layer: nn.Linear, grad: bool = False) -> torch.Tensor:
    if grad:
        return torch.cat([layer.weight.grad, layer.bias.grad[:, None]], dim=1).detach().clone()
    return torch.cat([layer.weight, layer.bias[:, None]], dim=1).detach().clone()


def exact_kfac(**kwargs) -> dict:
    config = {"lr": 0.25, "momentum": 0.0, "damping": 0.01, "kl_clip": None, "cold_iters": 0, "max_grad_norm": None}
    config.update(kwargs)
    return config


def relative_error(actual: torch.Tensor, expected: torch.Tensor) -> float:
    return float((actual.double() - expected.double()).norm() / expected.double().norm())


# --------------------------------------------------------------------------------------------- factors


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_factors_match_manual_per_sample_computation(dtype: torch.dtype) -> None:
    model = make_mlp(dtype=dtype)
    x_BI, _, noise_BO = make_data(dtype=dtype)
    expected = reference_factors(copy.deepcopy(model), x_BI, noise_BO)
    opt = KFAC(model, **exact_kfac())
    out_BO = model(x_BI)
    with opt.accumulate_stats() as updated:
        loss = fisher_loss_of(out_BO, noise_BO)
        loss.backward()
    assert updated
    tolerance = 1e-12 if dtype == torch.float64 else 1e-6
    for name in ("0", "2"):
        A, G = opt.factors(name)
        A_ref, G_ref = expected[name]
        assert A.dtype == torch.float64
        assert relative_error(A, A_ref) < tolerance
        assert relative_error(G, G_ref) < tolerance
    # The same G, written with the gradients of the mean loss: G = B^2 * mean(delta delta^T) = B * sum(...).
    out_BO = model(x_BI)
    out_BO.retain_grad()
    fisher_loss_of(out_BO, noise_BO).backward()
    delta_BO = out_BO.grad.double()
    assert relative_error(opt.factors("2")[1], BATCH * delta_BO.T @ delta_BO) < tolerance


def test_first_stats_step_initializes_and_later_steps_decay() -> None:
    model = make_mlp()
    opt = KFAC(model, **exact_kfac(stats_decay=0.9))
    x1, _, noise1 = make_data(seed=1)
    x2, _, noise2 = make_data(seed=2)
    ref1 = reference_factors(copy.deepcopy(model), x1, noise1)
    ref2 = reference_factors(copy.deepcopy(model), x2, noise2)

    with opt.accumulate_stats():
        fisher_loss_of(model(x1), noise1).backward()
    for name in ("0", "2"):
        A, G = opt.factors(name)
        assert relative_error(A, ref1[name][0]) < 1e-12  # initialized from the batch, no decay toward a prior
        assert relative_error(G, ref1[name][1]) < 1e-12
    with opt.accumulate_stats():
        fisher_loss_of(model(x2), noise2).backward()
    for name in ("0", "2"):
        A, G = opt.factors(name)
        assert relative_error(A, 0.9 * ref1[name][0] + 0.1 * ref2[name][0]) < 1e-12
        assert relative_error(G, 0.9 * ref1[name][1] + 0.1 * ref2[name][1]) < 1e-12


def test_ordinary_backward_does_not_touch_stats_and_grads_are_restored() -> None:
    model = make_mlp()
    opt = KFAC(model, **exact_kfac())
    x_BI, y_BO, noise_BO = make_data()
    assert opt.factors("0") == (None, None)
    real_loss_of(model(x_BI), y_BO).backward()  # before any stats step
    assert opt.factors("0") == (None, None)

    with opt.accumulate_stats():
        fisher_loss_of(model(x_BI), noise_BO).backward()
    snapshot = {name: tuple(f.clone() for f in opt.factors(name)) for name in opt.layer_names}

    # Ordinary backward passes outside the context, on a fresh and on a retained graph, change nothing.
    out_BO = model(x_BI)
    real_loss_of(out_BO, y_BO).backward(retain_graph=True)
    fisher_loss_of(out_BO, noise_BO).backward()
    for name in opt.layer_names:
        for factor, saved in zip(opt.factors(name), snapshot[name]):
            assert torch.equal(factor, saved)

    # .grad is exactly what it was before the context: same tensors, same values, None stays None.
    model.zero_grad(set_to_none=True)
    real_loss_of(model(x_BI), y_BO).backward()
    model[2].bias.grad = None
    before = {name: p.grad for name, p in model.named_parameters()}
    before_values = {name: None if g is None else g.clone() for name, g in before.items()}
    out_BO = model(x_BI)
    with opt.accumulate_stats():
        fisher_loss_of(out_BO, noise_BO).backward(retain_graph=True)
    for name, p in model.named_parameters():
        assert p.grad is before[name]
        if before_values[name] is None:
            assert p.grad is None
        else:
            assert torch.equal(p.grad, before_values[name])


def test_context_exception_changes_nothing() -> None:
    model = make_mlp()
    opt = KFAC(model, **exact_kfac())
    x_BI, _, noise_BO = make_data()
    with pytest.raises(ZeroDivisionError), opt.accumulate_stats():
        fisher_loss_of(model(x_BI), noise_BO).backward()
        _ = 1 / 0
    assert opt.factors("0") == (None, None)
    assert all(p.grad is None for p in model.parameters())


def test_stats_period_ts() -> None:
    model = make_mlp()
    opt = KFAC(model, **exact_kfac(Ts=2))
    x_BI, y_BO, noise_BO = make_data()
    due = []
    for _ in range(4):
        out_BO = model(x_BI)
        with opt.accumulate_stats() as updated:
            fisher_loss_of(out_BO, noise_BO).backward(retain_graph=True)
        due.append(updated)
        opt.zero_grad()
        real_loss_of(out_BO, y_BO).backward()
        opt.step()
        assert opt.stats_due == (opt.steps % 2 == 0)
    assert due == [True, False, True, False]


def test_repeated_calls_are_concatenated() -> None:
    """A layer called twice (on two halves, or on a 3-D input) gets the factors of one call on all rows."""

    class TwoCalls(nn.Module):
        def __init__(self, mlp: nn.Sequential) -> None:
            super().__init__()
            self.mlp = mlp

        def forward(self, x_BI: torch.Tensor) -> torch.Tensor:
            half = x_BI.shape[0] // 2
            return torch.cat([self.mlp(x_BI[:half]), self.mlp(x_BI[half:])])

    x_BI, _, noise_BO = make_data()
    single = make_mlp()
    expected = reference_factors(copy.deepcopy(single), x_BI, noise_BO)

    twice = TwoCalls(make_mlp())
    opt = KFAC(twice, **exact_kfac())
    with opt.accumulate_stats():
        fisher_loss_of(twice(x_BI), noise_BO).backward()

    batched = make_mlp()
    opt_3d = KFAC(batched, **exact_kfac())
    with opt_3d.accumulate_stats():
        out_TBO = batched(x_BI.reshape(2, BATCH // 2, N_IN))
        fisher_loss_of(out_TBO.reshape(BATCH, N_OUT), noise_BO).backward()

    for name in ("0", "2"):
        for optimizer, prefix in ((opt, "mlp."), (opt_3d, "")):
            A, G = optimizer.factors(prefix + name)
            assert relative_error(A, expected[name][0]) < 1e-12
            assert relative_error(G, expected[name][1]) < 1e-12


def test_tied_weights_between_modules_raise() -> None:
    first, second = nn.Linear(N_IN, N_IN), nn.Linear(N_IN, N_IN)
    second.weight = first.weight
    with pytest.raises(ValueError, match="Linear layers '0' and '1' share parameters"):
        KFAC(nn.Sequential(first, second))


# ---------------------------------------------------------------------------------------------- update


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_update_equals_dense_damped_fisher_solve(dtype: torch.dtype) -> None:
    model = make_mlp(dtype=dtype)
    x_BI, y_BO, noise_BO = make_data(dtype=dtype)
    expected_factors = reference_factors(copy.deepcopy(model), x_BI, noise_BO)
    lr, damping = 0.25, 0.01
    opt = KFAC(model, **exact_kfac(lr=lr, damping=damping, kl_clip=1e9))
    stats_and_grad(opt, model, x_BI, y_BO, noise_BO)
    grads = {name: weight_and_bias(model[int(name)], grad=True) for name in ("0", "2")}
    before = {name: weight_and_bias(model[int(name)]) for name in ("0", "2")}
    opt.step()
    assert opt.last_scale == 1.0
    tolerance = 1e-10 if dtype == torch.float64 else 1e-5
    expected_kl = 0.0
    for name in ("0", "2"):
        A, G = expected_factors[name]
        nat_OI = dense_natural_gradient(A, G, grads[name], damping)
        expected_kl += lr**2 * float((nat_OI * grads[name].double()).sum())
        delta_OI = weight_and_bias(model[int(name)]) - before[name]
        assert relative_error(delta_OI, -lr * nat_OI) < tolerance
    assert opt.last_kl == pytest.approx(expected_kl, rel=tolerance)


def test_eigendecomposition_period_tf() -> None:
    """With Tf=2 the second step reuses the eigenbasis of the first, although the factors moved."""
    model = make_mlp()
    opt = KFAC(model, **exact_kfac(Tf=2, stats_decay=0.5))
    x1, y1, noise1 = make_data(seed=1)
    x2, y2, noise2 = make_data(seed=2)
    stats_and_grad(opt, model, x1, y1, noise1)
    opt.step()
    old_factors = {name: tuple(f.clone() for f in opt.factors(name)) for name in opt.layer_names}
    stats_and_grad(opt, model, x2, y2, noise2)
    grads = {name: weight_and_bias(model[int(name)], grad=True) for name in ("0", "2")}
    before = {name: weight_and_bias(model[int(name)]) for name in ("0", "2")}
    opt.step()
    for name in ("0", "2"):
        nat_OI = dense_natural_gradient(*old_factors[name], grads[name], opt.damping)
        delta_OI = weight_and_bias(model[int(name)]) - before[name]
        assert relative_error(delta_OI, -opt.param_groups[0]["lr"] * nat_OI) < 1e-10


class TwoHeads(nn.Module):
    """Two independent linear heads on one input: ``a`` can be given an exactly zero gradient (the weight-0 loss
    of an actor during MACK's critic warm-up) while ``b`` learns."""

    def __init__(self, seed: int = 0) -> None:
        super().__init__()
        torch.manual_seed(seed)
        self.a = nn.Linear(N_IN, N_OUT).double()
        self.b = nn.Linear(N_IN, N_OUT).double()

    def step_grads(self, opt: KFAC, seed: int, a_weight: float) -> None:
        x_BI, y_BO, noise_BO = make_data(seed=seed)
        out_a, out_b = self.a(x_BI), self.b(x_BI)
        if opt.stats_due:
            with opt.accumulate_stats():
                (fisher_loss_of(out_a, noise_BO) + fisher_loss_of(out_b, noise_BO)).backward(retain_graph=True)
        opt.zero_grad()
        (a_weight * real_loss_of(out_a, y_BO) + real_loss_of(out_b, y_BO)).backward()


def test_zero_gradient_layer_costs_no_eigendecomposition_and_changes_nothing_else() -> None:
    """A layer whose gradient is exactly zero is not eigendecomposed and does not move. The other layer's update,
    KL clip included, is bit for bit that of an optimizer without the zero layer. When its gradient turns nonzero on
    a step that is not a refresh step (Tf=3), it gets the natural gradient of its current factors."""
    config = {"lr": 0.25, "momentum": 0.9, "damping": 0.01, "kl_clip": 1e-4, "cold_iters": 0, "Tf": 3}
    model, reference = TwoHeads(), TwoHeads()
    opt = KFAC(model, **config)
    ref_opt = KFAC(reference, params=reference.b.parameters(), **config)  # the zero head is not optimized at all
    a_before = weight_and_bias(model.a)
    for seed in (1, 2):
        model.step_grads(opt, seed, a_weight=0.0)
        reference.step_grads(ref_opt, seed, a_weight=0.0)
        assert torch.count_nonzero(model.a.weight.grad) == 0
        opt.step()
        ref_opt.step()
    layer_a = opt._layer("a")
    assert layer_a.initialized and layer_a.Q_A is None  # statistics collected, no eigendecomposition
    assert torch.equal(weight_and_bias(model.a), a_before)
    assert torch.equal(weight_and_bias(model.b), weight_and_bias(reference.b))
    assert opt.last_kl == ref_opt.last_kl and opt.last_scale == ref_opt.last_scale < 1.0  # the clip binds

    # step 3 is not a refresh step (steps 1 and 4 are); head a's first nonzero gradient still gets fresh eigenbases
    model.step_grads(opt, 3, a_weight=1.0)
    grad_OI = weight_and_bias(model.a, grad=True)
    A, G = (f.clone() for f in opt.factors("a"))
    opt.step()
    assert layer_a.Q_A is not None
    nat_OI = dense_natural_gradient(A, G, grad_OI, config["damping"])
    delta_OI = weight_and_bias(model.a) - a_before
    # momentum starts from zero on head a: its step is lr * (1 - momentum) * scale * nat
    expected_OI = -config["lr"] * (1 - config["momentum"]) * opt.last_scale * nat_OI
    assert relative_error(delta_OI, expected_OI) < 1e-10


class GaussianPolicy(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.mlp = make_mlp()
        self.log_std = nn.Parameter(torch.full((N_OUT,), -0.5, dtype=torch.float64))

    def loss(self, x_BI: torch.Tensor, y_BO: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean_BO = self.mlp(x_BI)
        dist = torch.distributions.Normal(mean_BO, self.log_std.exp())
        return -dist.log_prob(y_BO).sum(-1).mean(), mean_BO


def test_non_linear_params_get_momentum_sgd_and_state_dict_keys_unchanged() -> None:
    policy = GaussianPolicy()
    unhooked = copy.deepcopy(policy)
    lr, momentum = 0.1, 0.9
    opt = KFAC(policy, **exact_kfac(lr=lr, momentum=momentum))
    assert list(policy.state_dict().keys()) == list(unhooked.state_dict().keys())
    assert opt.layer_names == ["mlp.0", "mlp.2"]
    x_BI, y_BO, noise_BO = make_data()
    expected = policy.log_std.detach().clone()
    buf = torch.zeros_like(expected)
    for _ in range(3):
        loss, mean_BO = policy.loss(x_BI, y_BO)
        with opt.accumulate_stats():
            fisher_loss_of(mean_BO, noise_BO).backward(retain_graph=True)
        opt.zero_grad()
        loss.backward()
        grad = policy.log_std.grad.clone()
        buf = momentum * buf + grad
        expected = expected - lr * (1 - momentum) * buf  # Baselines' convention: steady-state step lr * grad
        opt.step()
        assert torch.allclose(policy.log_std.detach(), expected, rtol=0, atol=1e-12)
    assert list(policy.state_dict().keys()) == list(unhooked.state_dict().keys())
    assert all(type(a) is type(b) for a, b in zip(policy.modules(), unhooked.modules()))


def test_param_groups_lr_and_kl_includes_raw_grads() -> None:
    """Several groups with their own lr; vFv sums lr_p^2 <nat_p, g_p>, with nat = g for log_std."""
    policy = GaussianPolicy()
    opt = KFAC(
        policy,
        params=[{"params": policy.mlp.parameters()}, {"params": [policy.log_std], "lr": 0.05}],
        **exact_kfac(lr=0.2),
    )
    for group, lr in zip(opt.param_groups, (0.3, 0.07)):  # what SB3's update_learning_rate does
        group["lr"] = lr
    x_BI, y_BO, noise_BO = make_data()
    loss, mean_BO = policy.loss(x_BI, y_BO)
    with opt.accumulate_stats():
        fisher_loss_of(mean_BO, noise_BO).backward(retain_graph=True)
    opt.zero_grad()
    loss.backward()
    grads = {p: p.grad.clone() for p in policy.parameters()}
    before = {p: p.detach().clone() for p in policy.parameters()}
    opt.step()
    # With momentum 0 and no clipping, delta_p = -lr_p nat_p, so lr_p^2 <nat_p, g_p> = -lr_p <delta_p, g_p>.
    kl = 0.0
    for group in opt.param_groups:
        for p in group["params"]:
            kl += -group["lr"] * float(((p.detach() - before[p]) * grads[p]).sum())
    assert opt.last_kl == pytest.approx(kl, rel=1e-10)
    log_std_delta = policy.log_std.detach() - before[policy.log_std]
    assert torch.allclose(log_std_delta, -0.07 * grads[policy.log_std], rtol=0, atol=1e-14)


def _one_step_deltas(params_of, kl_clip) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor], KFAC]:
    policy = GaussianPolicy()
    opt = KFAC(policy, params=params_of(policy), **exact_kfac(lr=0.2, kl_clip=kl_clip))
    x_BI, y_BO, noise_BO = make_data()
    loss, mean_BO = policy.loss(x_BI, y_BO)
    with opt.accumulate_stats():
        fisher_loss_of(mean_BO, noise_BO).backward(retain_graph=True)
    opt.zero_grad()
    loss.backward()
    grads = {name: p.grad.clone() for name, p in policy.named_parameters()}
    before = {name: p.detach().clone() for name, p in policy.named_parameters()}
    opt.step()
    return {name: p.detach() - before[name] for name, p in policy.named_parameters()}, grads, opt


def test_a_param_group_with_its_own_kl_clip_is_a_separate_kl_block() -> None:
    """The mlp shares the optimizer's joint clip, log_std has a block of its own: each block's step is scaled by
    min(1, sqrt(clip / vFv of its own parameters)), so one block's huge KL does not shrink the other's step."""
    free, grads, _ = _one_step_deltas(lambda p: [{"params": p.mlp.parameters()}, {"params": [p.log_std]}], None)
    lr = 0.2
    kl_mlp = sum(-lr * float((free[n] * grads[n]).sum()) for n in free if n.startswith("mlp"))
    kl_std = -lr * float((free["log_std"] * grads["log_std"]).sum())
    clip_mlp, clip_std = kl_mlp / 4, kl_std * 100  # the mlp's block binds (scale 1/2), log_std's does not
    blocked, _, opt = _one_step_deltas(
        lambda p: [{"params": p.mlp.parameters()}, {"params": [p.log_std], "kl_clip": clip_std}], clip_mlp
    )
    for name in free:
        scale = 1.0 if name == "log_std" else 0.5
        torch.testing.assert_close(blocked[name], scale * free[name], rtol=1e-9, atol=1e-14)
    assert opt.last_group_kl == pytest.approx([kl_mlp, kl_std], rel=1e-9)
    assert opt.last_group_scale == pytest.approx([0.5, 1.0], rel=1e-9)
    assert opt.last_kl == pytest.approx(kl_mlp + kl_std, rel=1e-9) and opt.last_scale == pytest.approx(0.5)
    # without its own key, the same groups share Baselines' one joint clip
    joint, _, opt = _one_step_deltas(lambda p: [{"params": p.mlp.parameters()}, {"params": [p.log_std]}], clip_mlp)
    scale = math.sqrt(clip_mlp / (kl_mlp + kl_std))
    for name in free:
        torch.testing.assert_close(joint[name], scale * free[name], rtol=1e-9, atol=1e-14)


def test_weight_decay_is_added_to_the_gradient() -> None:
    policy = GaussianPolicy()
    opt = KFAC(policy, **exact_kfac(lr=0.1, weight_decay=0.5))
    x_BI, y_BO, noise_BO = make_data()
    loss, mean_BO = policy.loss(x_BI, y_BO)
    with opt.accumulate_stats():
        fisher_loss_of(mean_BO, noise_BO).backward(retain_graph=True)
    opt.zero_grad()
    loss.backward()
    before = policy.log_std.detach().clone()
    expected = before - 0.1 * (policy.log_std.grad + 0.5 * before)
    opt.step()
    assert torch.allclose(policy.log_std.detach(), expected, rtol=0, atol=1e-14)


def test_kl_clipping() -> None:
    model = make_mlp()
    x_BI, y_BO, noise_BO = make_data()
    expected_factors = reference_factors(copy.deepcopy(model), x_BI, noise_BO)
    kl_clip, lr = 1e-6, 0.25
    opt = KFAC(model, **exact_kfac(lr=lr, kl_clip=kl_clip))
    stats_and_grad(opt, model, x_BI, y_BO, noise_BO)
    before = {name: weight_and_bias(model[int(name)]) for name in ("0", "2")}
    opt.step()
    assert opt.last_scale < 1.0
    assert opt.last_scale == pytest.approx(math.sqrt(kl_clip / opt.last_kl), rel=1e-12)
    # The realized step's quadratic form under the damped K-FAC Fisher equals the KL bound.
    realized = 0.0
    for name in ("0", "2"):
        A, G = expected_factors[name]
        delta = (weight_and_bias(model[int(name)]) - before[name]).T.reshape(-1)
        F = torch.kron(A, G) + opt.damping * torch.eye(delta.numel(), dtype=torch.float64)
        realized += float(delta @ F @ delta)
    assert realized == pytest.approx(kl_clip, rel=1e-8)


@pytest.mark.parametrize("kl_clip", [None, 1e-6])
@pytest.mark.parametrize("grad_scale", [1.0, 1e3])
def test_kfac_step_is_the_kl_clipped_natural_step_whatever_the_gradient_norm(
    kl_clip: float | None, grad_scale: float
) -> None:
    """The K-FAC phase preconditions the raw gradient (Baselines): ``max_grad_norm`` does not touch it. So a
    gradient scaled by 1e3 gives the same step when the KL clip binds and a 1e3 times larger one when it does
    not, and each step is ``-lr * min(1, sqrt(kl_clip / vFv)) * nat`` exactly."""
    model = make_mlp()
    x_BI, y_BO, noise_BO = make_data()
    expected_factors = reference_factors(copy.deepcopy(model), x_BI, noise_BO)
    lr, damping = 0.25, 0.01
    opt = KFAC(model, **exact_kfac(lr=lr, damping=damping, kl_clip=kl_clip, max_grad_norm=0.5))
    stats_and_grad(opt, model, x_BI, y_BO, noise_BO)
    for param in model.parameters():
        param.grad.mul_(grad_scale)
    grads = {name: weight_and_bias(model[int(name)], grad=True) for name in ("0", "2")}
    assert opt.max_grad_norm < sum(float(g.norm() ** 2) for g in grads.values()) ** 0.5
    before = {name: weight_and_bias(model[int(name)]) for name in ("0", "2")}
    opt.step()
    nats = {name: dense_natural_gradient(*expected_factors[name], grads[name], damping) for name in grads}
    vFv = sum(lr**2 * float((nats[name] * grads[name]).sum()) for name in grads)
    scale = 1.0 if kl_clip is None else min(1.0, math.sqrt(kl_clip / vFv))
    assert (scale < 1.0) == (kl_clip is not None)  # the clip binds in exactly the clipped cases
    assert opt.last_kl == pytest.approx(vFv, rel=1e-10)
    for name in grads:
        delta_OI = weight_and_bias(model[int(name)]) - before[name]
        assert relative_error(delta_OI, -lr * scale * nats[name]) < 1e-10
    if kl_clip is not None:  # the clipped step does not depend on the gradient's norm at all
        unscaled = make_mlp()
        opt_unscaled = KFAC(unscaled, **exact_kfac(lr=lr, damping=damping, kl_clip=kl_clip, max_grad_norm=0.5))
        stats_and_grad(opt_unscaled, unscaled, x_BI, y_BO, noise_BO)
        opt_unscaled.step()
        for p, q in zip(model.parameters(), unscaled.parameters()):
            assert torch.allclose(p, q, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("cold_lr", [None, 0.05])
def test_cold_iterations_are_plain_sgd(cold_lr: float | None) -> None:
    model = make_mlp(dtype=torch.float32)
    sgd_model = copy.deepcopy(model)
    lr, momentum, max_norm, cold_iters = 0.1, 0.9, 0.5, 3
    opt = KFAC(model, lr=lr, momentum=momentum, max_grad_norm=max_norm, cold_iters=cold_iters, cold_lr=cold_lr)
    base_lr = lr if cold_lr is None else cold_lr
    # Baselines' cold start: tf.train.MomentumOptimizer(cold_lr, momentum) on globally clipped gradients, i.e.
    # torch's SGD at cold_lr (no (1 - momentum) factor, unlike the K-FAC phase)
    sgd = torch.optim.SGD(sgd_model.parameters(), lr=base_lr, momentum=momentum)
    for step in range(cold_iters + 1):
        x_BI, y_BO, noise_BO = make_data(seed=10 + step, dtype=torch.float32)
        stats_and_grad(opt, model, x_BI, y_BO, noise_BO)
        opt.step()
        sgd.zero_grad()
        real_loss_of(sgd_model(x_BI), y_BO).backward()
        nn.utils.clip_grad_norm_(sgd_model.parameters(), max_norm)
        sgd.step()
        close = all(torch.allclose(p, q, rtol=0, atol=1e-6) for p, q in zip(model.parameters(), sgd_model.parameters()))
        if step < cold_iters:
            assert close, f"cold step {step} differs from SGD"
            assert math.isnan(opt.last_kl) and opt.last_scale == 1.0
        else:
            assert not close  # first preconditioned step
            assert math.isfinite(opt.last_kl) and 0.0 < opt.last_scale <= 1.0


# ---------------------------------------------------------------------------------------------- state


def train_steps(opt: KFAC, model: nn.Module, seeds: range) -> None:
    for seed in seeds:
        stats_and_grad(opt, model, *make_data(seed=seed, dtype=torch.float32))
        opt.step()


def _earlier_format(opt: KFAC) -> dict:
    """The state dict format before the checkpoint-size change: full factors and every eigendecomposition."""
    state = copy.deepcopy(opt.state_dict())
    for layer in opt._layers:
        state["kfac"]["layers"][layer.name] = {
            "initialized": layer.initialized,
            "has_bias": layer.bias is not None,
            "shape": (layer.module.out_features, layer.module.in_features),
            **{key: None if getattr(layer, key) is None else getattr(layer, key).clone() for key in KEYS},
        }
    return state


KEYS = ("A", "G", "Q_A", "e_A", "Q_G", "e_G")


@pytest.mark.parametrize("earlier_format", [False, True])
@pytest.mark.parametrize("Tf", [1, 2])
def test_state_dict_round_trip_is_bit_identical(Tf: int, earlier_format: bool) -> None:
    """Saved without the eigenbases when they are the current factors' (Tf=1; recomputed on load), with them when
    they are stale (Tf=2, step 2 keeps step 1's), or in the earlier full format: the resumed run is identical."""
    config = {"cold_iters": 1, "Tf": Tf, "lr": 0.25, "momentum": 0.9, "kl_clip": 0.01}
    model = make_mlp(seed=0, dtype=torch.float32)
    opt = KFAC(model, **config)
    train_steps(opt, model, range(3))
    buffer = io.BytesIO()
    torch.save(
        {"model": model.state_dict(), "opt": _earlier_format(opt) if earlier_format else opt.state_dict()}, buffer
    )
    buffer.seek(0)
    saved = torch.load(buffer)
    assert saved["opt"]["kfac"]["steps"] == 3
    assert set(saved["opt"]["kfac"]["layers"]) == {"0", "2"}
    if not earlier_format:
        entry = saved["opt"]["kfac"]["layers"]["2"]
        assert entry["eigen"] == ("current" if Tf == 1 else "stored") and ("Q_A" in entry) == (Tf == 2)
        assert entry["A_triu"].shape == ((N_HIDDEN + 1) * (N_HIDDEN + 2) // 2,)

    fresh_model = make_mlp(seed=123, dtype=torch.float32)
    fresh_opt = KFAC(fresh_model, **config)
    fresh_model.load_state_dict(saved["model"])
    fresh_opt.load_state_dict(saved["opt"])
    assert fresh_opt.steps == 3
    for layer, fresh in zip(opt._layers, fresh_opt._layers):
        for key in KEYS:
            assert torch.equal(getattr(layer, key), getattr(fresh, key)), key

    # With Tf=2, step 4 does not recompute eigenbases, so it also checks the restored eigendecompositions.
    train_steps(opt, model, range(3, 5))
    train_steps(fresh_opt, fresh_model, range(3, 5))
    for p, q in zip(model.parameters(), fresh_model.parameters()):
        assert torch.equal(p, q)
    for name in opt.layer_names:
        for factor, fresh_factor in zip(opt.factors(name), fresh_opt.factors(name)):
            assert torch.equal(factor, fresh_factor)
    assert opt.last_kl == fresh_opt.last_kl and opt.last_scale == fresh_opt.last_scale


def test_mismatched_state_dict_raises() -> None:
    opt = KFAC(make_mlp())
    wider = nn.Sequential(nn.Linear(N_IN, 6), nn.Tanh(), nn.Linear(6, N_OUT)).double()
    with pytest.raises(ValueError, match=r"layer '0': shape \(out, in\) = \(6, 4\), expected \(8, 4\)"):
        opt.load_state_dict(KFAC(wider).state_dict())

    deeper = nn.Sequential(nn.Linear(N_IN, 8), nn.Tanh(), nn.Linear(8, 8), nn.Tanh(), nn.Linear(8, N_OUT)).double()
    with pytest.raises(ValueError, match=r"missing \[\], unexpected \['4'\]"):
        opt.load_state_dict(KFAC(deeper).state_dict())

    no_bias = nn.Sequential(nn.Linear(N_IN, 8, bias=False), nn.Tanh(), nn.Linear(8, N_OUT)).double()
    with pytest.raises(ValueError, match="layer '0': has_bias=False"):
        opt.load_state_dict(KFAC(no_bias).state_dict())

    with pytest.raises(ValueError, match="Not a KFAC state dict"):
        opt.load_state_dict(torch.optim.SGD(make_mlp().parameters(), lr=0.1).state_dict())


def test_mismatched_factor_shape_raises() -> None:
    opt = KFAC(make_mlp())
    state = KFAC(make_mlp()).state_dict()
    state["kfac"]["layers"]["0"]["G_triu"] = torch.ones(21, dtype=torch.float64)
    with pytest.raises(ValueError, match=r"layer '0': 'G_triu' has shape \(21,\), expected \(36,\)"):
        opt.load_state_dict(state)
    # the earlier format (full factors and eigendecompositions) is read and checked too
    entry = state["kfac"]["layers"]["0"]
    for key in ("A_triu", "G_triu", "eigen"):
        del entry[key]
    entry.update(A=None, Q_A=None, e_A=None, Q_G=None, e_G=None, G=torch.eye(6, dtype=torch.float64))
    with pytest.raises(ValueError, match=r"layer '0': 'G' has shape \(6, 6\), expected \(8, 8\)"):
        opt.load_state_dict(state)


def test_deep_copy_of_hooked_model_is_inert() -> None:
    model = make_mlp()
    opt = KFAC(model, **exact_kfac())
    clone = copy.deepcopy(model)
    x_BI, _, noise_BO = make_data()
    with opt.accumulate_stats():
        fisher_loss_of(clone(x_BI), noise_BO).backward()
    assert opt.factors("0") == (None, None)
    opt.remove_hooks()
    with opt.accumulate_stats():
        fisher_loss_of(model(x_BI), noise_BO).backward()
    assert opt.factors("0") == (None, None)


# ------------------------------------------------------------------------------------------ robustness


def assert_finite(model: nn.Module) -> None:
    assert all(torch.isfinite(p).all() for p in model.parameters())


@contextmanager
def expect_warnings(*patterns: str) -> Iterator[None]:
    """Record every warning of the block and require one RuntimeWarning matching each pattern."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    messages = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    for pattern in patterns:
        assert any(re.search(pattern, message) for message in messages), (pattern, messages)


def test_nan_factor_falls_back_to_plain_gradient_and_recovers() -> None:
    model = make_mlp()
    opt = KFAC(model, **exact_kfac())
    x_BI, y_BO, noise_BO = make_data()
    stats_and_grad(opt, model, x_BI, y_BO, noise_BO)
    opt.factors("0")[0][1, 1] = float("nan")
    grad_OI = weight_and_bias(model[0], grad=True)
    before = weight_and_bias(model[0])
    with pytest.warns(RuntimeWarning, match="layer '0'"):
        opt.step()
    assert_finite(model)
    assert torch.allclose(weight_and_bias(model[0]) - before, -opt.param_groups[0]["lr"] * grad_OI, atol=1e-14)
    # The next stats step re-initializes the broken factor from the batch, and preconditioning resumes.
    with pytest.warns(RuntimeWarning, match="re-initializing"):
        stats_and_grad(opt, model, x_BI, y_BO, noise_BO)
    assert torch.isfinite(opt.factors("0")[0]).all()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        opt.step()
    assert_finite(model)


def test_nan_gradient_is_skipped() -> None:
    model = make_mlp()
    opt = KFAC(model, **exact_kfac(momentum=0.9, max_grad_norm=0.5, kl_clip=0.001))
    x_BI, y_BO, noise_BO = make_data()
    stats_and_grad(opt, model, x_BI, y_BO, noise_BO)
    model[0].weight.grad[0, 0] = float("inf")
    before = model[0].weight.detach().clone()
    with pytest.warns(RuntimeWarning, match=r"parameter '0\.weight'"):
        opt.step()
    assert_finite(model)
    assert torch.equal(model[0].weight, before)
    assert math.isfinite(opt.last_kl)


def test_nan_fisher_batch_is_ignored() -> None:
    model = make_mlp()
    opt = KFAC(model, **exact_kfac())
    x_BI, y_BO, noise_BO = make_data()
    stats_and_grad(opt, model, x_BI, y_BO, noise_BO)
    saved = opt.factors("2")[1].clone()
    bad_noise = noise_BO.clone()
    bad_noise[0, 0] = float("nan")
    with expect_warnings(
        "non-finite curvature statistics for layer '0'", "non-finite curvature statistics for layer '2'"
    ):
        stats_and_grad(opt, model, x_BI, y_BO, bad_noise)
    assert torch.equal(opt.factors("2")[1], saved)


def test_eigh_failure_falls_back(monkeypatch: pytest.MonkeyPatch) -> None:
    model = make_mlp()
    opt = KFAC(model, **exact_kfac())
    stats_and_grad(opt, model, *make_data())

    def failing_eigh(*args, **kwargs):
        raise torch.linalg.LinAlgError("simulated failure")

    monkeypatch.setattr(torch.linalg, "eigh", failing_eigh)
    grads = [p.grad.clone() for p in model.parameters()]
    before = [p.detach().clone() for p in model.parameters()]
    with expect_warnings("eigendecomposition failed for layer '0'", "eigendecomposition failed for layer '2'"):
        opt.step()
    for p, p_before, grad in zip(model.parameters(), before, grads):
        assert torch.allclose(p - p_before, -opt.param_groups[0]["lr"] * grad, atol=1e-14)


def test_missing_stats_warns_and_uses_plain_gradient() -> None:
    model = make_mlp()
    opt = KFAC(model, **exact_kfac())
    x_BI, y_BO, _ = make_data()
    real_loss_of(model(x_BI), y_BO).backward()
    with expect_warnings("no curvature statistics for layer '0'", "no curvature statistics for layer '2'"):
        opt.step()
    assert_finite(model)


# -------------------------------------------------------------------------------------------- learning


def test_kfac_beats_sgd_on_ill_conditioned_regression() -> None:
    """Least squares with badly scaled inputs: K-FAC reaches a lower loss than SGD at the same lr."""
    generator = torch.Generator().manual_seed(0)
    x_BI = torch.randn(128, N_IN, generator=generator) * torch.tensor([3.0, 1.0, 0.3, 0.1])
    teacher = torch.randn(N_IN, 1, generator=generator)
    y_B1 = torch.tanh(x_BI @ teacher) + 0.01 * torch.randn(128, 1, generator=generator)

    def run(use_kfac: bool) -> float:
        torch.manual_seed(0)
        model = nn.Sequential(nn.Linear(N_IN, 16), nn.Tanh(), nn.Linear(16, 1))
        lr = 0.02
        if use_kfac:
            opt = KFAC(model, lr=lr, cold_iters=0, kl_clip=0.01, max_grad_norm=None)
        else:
            opt = torch.optim.SGD(model.parameters(), lr=lr * (1 - 0.9), momentum=0.9)  # same step convention
        noise = torch.Generator().manual_seed(1)
        for _ in range(100):
            out_B1 = model(x_BI)
            if use_kfac:
                with opt.accumulate_stats():
                    sampled_B1 = out_B1.detach() + torch.randn(out_B1.shape, generator=noise)
                    (0.5 * ((out_B1 - sampled_B1) ** 2).mean()).backward(retain_graph=True)
            opt.zero_grad()
            (0.5 * ((out_B1 - y_B1) ** 2).mean()).backward()
            opt.step()
        with torch.no_grad():
            return float(0.5 * ((model(x_BI) - y_B1) ** 2).mean())

    kfac_loss, sgd_loss = run(True), run(False)
    assert math.isfinite(kfac_loss)
    assert kfac_loss < 0.25 * sgd_loss, (kfac_loss, sgd_loss)
