"""K-FAC (Kronecker-factored approximate curvature) optimizer for MACK, the multi-agent ACKTR generator.

Why this module exists: Stable-Baselines3 dropped ACKTR when it moved to PyTorch, and there is no maintained
PyTorch K-FAC on PyPI. ``kfac-pytorch`` is installable from git only, and the widely copied ACKTR
``KFACOptimizer`` depends on the removed ``torch.symeig`` and rewrites the model's modules. This is a small,
independent implementation of what MACK needs. It registers hooks and never wraps or replaces modules, so the
model's ``state_dict()`` keys stay the same.

What it does, per ``nn.Linear`` submodule (weight and bias preconditioned together):

* Kronecker factors ``A = E[a a^T]`` over the layer inputs ``a`` (with a column of ones appended when the bias
  is optimized, which folds the bias into the weight) and ``G = E[g g^T]`` over the gradients ``g`` w.r.t. the
  layer's pre-activation outputs. The backpropagated output gradients are multiplied by ``N``, the number of
  rows the layer saw, so that for a fisher loss *averaged* over ``N`` samples, ``G`` is the average over
  samples of the per-sample outer product (the ACKTR convention).
* The natural gradient of the layer's gradient ``V`` (shape ``out x in[+1]``),
  ``Q_G [(Q_G^T V Q_A) / (e_G e_A^T + damping)] Q_A^T``, which is exactly
  ``(A ⊗ G + damping * I)^{-1} vec(V)`` with column-major ``vec``.
* KL clipping of the whole step and a momentum-SGD update.

Parameters that are not the weight or bias of an ``nn.Linear`` (a Gaussian ``log_std``, conv layers, ...)
get plain momentum SGD with their group's learning rate and momentum. Their raw gradient still counts
towards the KL estimate.

What it is checked against: ``tests/test_kfac.py`` builds ``A`` and ``G`` by hand from per-sample gradients,
forms the dense damped Fisher ``kron(A, G) + damping * I`` and solves it directly. The applied update must
match ``-lr * (A ⊗ G + damping I)^{-1} g`` to 1e-10 relative for float64 models and 1e-5 for float32 ones.
The tests also cover the KL clip, cold-start SGD, a bit-identical state-dict round trip and NaN robustness.

Typical use (one MACK update)::

    opt = KFAC(policy)                       # actor + critic of one policy group
    ...                                      # forward pass: log_probs, values, entropy, ...
    with opt.accumulate_stats():             # curvature statistics only inside this block
        fisher_loss.backward(retain_graph=True)
    opt.zero_grad()
    loss.backward()
    opt.step()
    logger.record("train/kl", opt.last_kl)
"""

from __future__ import annotations

import math
import warnings
import weakref
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

__all__ = ["KFAC"]

# Factors and eigendecompositions run in float64 even for float32 models: this keeps the small-eigenvalue
# directions accurate, because damping is small. The rotations of the preconditioner then run in the gradient's
# dtype with float32 copies of the eigenbases (made once per eigendecomposition), which halves their cost and
# stays within 1e-5 of the exact float64 natural gradient (tests/test_kfac.py).
_FACTOR_DTYPE = torch.float64
# a layer's curvature state, as restored by load_state_dict
_FACTOR_KEYS = ("A", "G", "Q_A", "e_A", "Q_G", "e_G")


def _symmetrized(M: torch.Tensor) -> torch.Tensor:
    """``(M + M^T) / 2``: exactly symmetric (float addition commutes), whatever order the matrix product summed
    in, so a state dict can store the upper triangle only and rebuild the factor bit for bit."""
    return (M + M.T) / 2


def _triangle(M: torch.Tensor) -> torch.Tensor:
    """Upper triangle (diagonal included) of a symmetric matrix, row by row: ``n (n + 1) / 2`` values."""
    rows, cols = torch.triu_indices(M.shape[0], M.shape[0], device=M.device)
    return M[rows, cols].clone()


def _from_triangle(values: torch.Tensor, n: int) -> torch.Tensor:
    """The symmetric ``n x n`` matrix whose upper triangle :func:`_triangle` returned."""
    rows, cols = torch.triu_indices(n, n, device=values.device)
    M = values.new_zeros(n, n)
    M[rows, cols] = values
    M[cols, rows] = values
    return M


def _all_finite(*tensors: torch.Tensor) -> bool:
    """Whether every element of the tensors is finite, with one reduction per tensor and one host sync: a
    float64 sum is NaN or infinite when some element is, and otherwise finite unless elements approach 1e308,
    far beyond any factor, gradient or update K-FAC produces (those would be flagged as non-finite)."""
    total = tensors[0].sum(dtype=torch.float64)
    for t in tensors[1:]:
        total = total + t.sum(dtype=torch.float64)
    return bool(torch.isfinite(total))


@dataclass(eq=False)
class _KFACLayer:
    """Curvature state of one ``nn.Linear`` submodule.

    :param name: module path from ``model.named_modules()``; the stable key in ``state_dict()``.
    :param module: the linear layer.
    :param weight: the layer's weight parameter (always optimized).
    :param bias: the layer's bias parameter if it exists and is optimized, else ``None``.
    """

    name: str
    module: nn.Linear
    weight: nn.Parameter
    bias: nn.Parameter | None
    # Running averages: A is (in[+1]) x (in[+1]) and G is out x out, float64. None until the first stats step.
    A: torch.Tensor | None = None
    G: torch.Tensor | None = None
    # Eigendecompositions A = Q_A diag(e_A) Q_A^T and G = Q_G diag(e_G) Q_G^T, with eigenvalues clipped to >= 0.
    Q_A: torch.Tensor | None = None
    e_A: torch.Tensor | None = None
    Q_G: torch.Tensor | None = None
    e_G: torch.Tensor | None = None
    # Working copies for the preconditioner, in the weight's dtype: (Q_G, Q_A, 1 / (e_G e_A^T + damping),
    # damping). Derived from the eigendecompositions (never saved); rebuilt after each one.
    precond: tuple[torch.Tensor, torch.Tensor, torch.Tensor, float] | None = None
    # Whether the eigendecompositions are those of the current A and G (then a state dict leaves them out and
    # load_state_dict recomputes them); False once a stats step has changed the factors after the decomposition.
    eigen_current: bool = False

    @property
    def a_dim(self) -> int:
        return self.module.in_features + (1 if self.bias is not None else 0)

    @property
    def g_dim(self) -> int:
        return self.module.out_features

    @property
    def initialized(self) -> bool:
        return self.A is not None and self.G is not None

    def clear_eigen(self) -> None:
        self.Q_A = self.e_A = self.Q_G = self.e_G = None
        self.precond = None
        self.eigen_current = False


class _ForwardHook:
    """Forward hook that remembers a linear layer's input and puts a tensor hook on its output.

    The activation is a detached reference kept only in the closure of the output's gradient hook. It lives
    as long as the autograd graph and is never copied. The hook holds the optimizer through a weak reference.
    Pickled or deep-copied models get an inert copy of the hook, so a copy of the model never feeds
    statistics into this optimizer.

    :param optimizer: the owning optimizer.
    :param name: the layer name used as the key for the collected samples.
    """

    def __init__(self, optimizer: KFAC, name: str) -> None:
        self.name = name
        self._optimizer_ref: Callable[[], KFAC | None] = weakref.ref(optimizer)

    def __getstate__(self) -> dict[str, Any]:
        return {"name": self.name}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.name = state["name"]
        self._optimizer_ref = lambda: None

    def __call__(self, module: nn.Module, args: tuple[Any, ...], kwargs: dict[str, Any], output: Any) -> None:
        optimizer = self._optimizer_ref()
        if optimizer is None or not isinstance(output, torch.Tensor) or not output.requires_grad:
            return
        inputs = args[0] if args else kwargs.get("input")
        if not isinstance(inputs, torch.Tensor):
            return
        activations = inputs.detach()
        optimizer_ref = self._optimizer_ref
        name = self.name

        def grad_hook(grad_output: torch.Tensor) -> None:
            opt = optimizer_ref()
            if opt is not None and opt._collecting:
                opt._collected.setdefault(name, []).append((activations, grad_output.detach()))

        output.register_hook(grad_hook)


class KFAC(torch.optim.Optimizer):
    """K-FAC optimizer with ACKTR-style KL clipping and momentum, for one model (e.g. an actor + critic).

    Every ``nn.Linear`` submodule whose weight is optimized is preconditioned with the Kronecker factors
    ``A`` (inputs, with a ones column if the bias is optimized too) and ``G`` (pre-activation gradients). All
    other optimized parameters get plain momentum SGD. The defaults are those of OpenAI Baselines ACKTR.

    Statistics are only gathered inside :meth:`accumulate_stats`. Forward hooks keep references to the
    layer inputs on every differentiable forward pass, but ``A`` and ``G`` only change when the sampled-Fisher
    loss is backpropagated inside that context. ``A`` and ``G`` are *initialized from the first stats batch*:
    there is no identity or zero start to decay away from. Later stats steps use the running average
    ``stats_decay * old + (1 - stats_decay) * new``.

    A Linear layer that is called several times in the recorded forward (weight sharing, or agents of one
    group forwarded separately) is handled as if it had been called once on the concatenated rows. The
    scaling convention then assumes the fisher loss is the mean over all ``N`` concatenated rows.

    :meth:`step` does, in order:

    1. drops parameters with a non-finite gradient for this step (with a warning) and adds
       ``weight_decay * p`` to the gradient (L2, preconditioned like the rest of the gradient);
    2. during the first ``cold_iters`` steps, plain momentum SGD as in OpenAI Baselines' K-FAC, whose cold
       start is a separate ``tf.train.MomentumOptimizer(cold_lr, momentum)`` fed with the gradients clipped to
       the global norm ``max_grad_norm``: ``buf = momentum * buf + clip(grad)``, ``p -= cold_lr * buf`` (no
       ``(1 - momentum)`` factor there), without preconditioning or KL clipping. The momentum buffers are reset
       once, when preconditioning starts (a separate optimizer, like in Baselines). Gradient-norm clipping
       happens here only;
    3. otherwise, every ``Tf``-th preconditioned step recomputes the eigendecompositions of ``A`` and ``G``
       (``torch.linalg.eigh`` in float64, eigenvalues clipped at 0) and preconditions each layer's *raw*
       gradient with ``(A ⊗ G + damping I)^{-1}`` (Baselines' ``getKfacPrecondUpdates`` gets the unclipped
       gradients: clipping there would shrink every step that the KL clip does not bind by the clip factor).
       A layer whose gradient is exactly zero keeps it as its direction (its natural gradient is zero too) and
       costs no eigendecomposition; when that skips a refresh, the layer's next nonzero step refreshes;
    4. KL clipping: ``vFv = sum_p lr_p^2 * <nat_p, grad_p>`` over all parameters, where ``grad_p`` is the raw
       gradient and ``nat_p = grad_p`` for parameters that are not preconditioned (Baselines' estimate). The step
       is scaled by ``min(1, sqrt(kl_clip / vFv))``. By default (Baselines) this is one joint clip over every
       parameter. A param group with its own ``"kl_clip"`` key (a float or ``None``) is a separate KL block: its
       ``vFv`` sums its own parameters only and its step is scaled by its own factor (e.g. an actor and a critic
       each with their own trust region, as Baselines' continuous-control ACKTR did with two optimizers);
    5. momentum update as in OpenAI Baselines' K-FAC (a momentum optimizer run at ``lr * (1 - momentum)``):
       ``buf = momentum * buf + scale * nat`` (``buf`` starts at zero) and ``p -= lr * (1 - momentum) * buf``,
       i.e. ``torch.optim.SGD(lr=lr * (1 - momentum), momentum=momentum)``; the steady-state step is
       ``lr * scale * nat``, the step the KL clip bounds. With ``momentum=0`` this is plain natural-gradient
       descent ``p -= lr * scale * nat``.

    Robustness: if a factor or its eigendecomposition is non-finite, ``eigh`` fails, or a layer's natural
    gradient is non-finite, a warning names the layer and that layer uses its plain gradient for
    this step. A non-finite running factor is re-initialized from the next stats batch. No NaN or Inf is
    ever written into parameters.

    Diagnostics, refreshed by every :meth:`step`: ``last_kl`` (the ``vFv`` estimate before clipping, NaN
    during cold steps; summed over KL blocks), ``last_scale`` (the KL-clip scale, 1.0 during cold steps; the
    smallest over blocks), ``last_group_kl`` / ``last_group_scale`` (per param group, the values of its block)
    and ``last_grad_norm`` (the global norm of the raw gradient).

    :param model: module whose ``nn.Linear`` submodules are preconditioned. Hooks are registered on it. Its
        modules and ``state_dict()`` keys are left unchanged.
    :param lr: learning rate (per group, key ``"lr"``; SB3's ``update_learning_rate`` works).
    :param momentum: momentum coefficient (per group); 0 disables momentum.
    :param damping: Tikhonov damping added to the eigenvalue products ``e_G e_A^T`` (Baselines' ``epsilon``).
    :param kl_clip: bound on the KL estimate ``vFv`` of one step; ``None`` disables KL clipping.
    :param stats_decay: running-average decay of the factors, in ``[0, 1)``.
    :param Ts: stats period. :meth:`accumulate_stats` only collects when ``steps % Ts == 0`` (see
        :attr:`stats_due`).
    :param Tf: eigendecomposition period, counted in preconditioned (non-cold) steps.
    :param cold_iters: number of initial steps done with plain momentum SGD.
    :param cold_lr: learning rate of the cold steps (per group); ``None`` means the group's current ``lr``.
    :param max_grad_norm: global gradient-norm clipping threshold of the cold-start SGD steps (step 2; the K-FAC
        steps are never norm-clipped, as in Baselines); ``None`` disables clipping.
    :param weight_decay: L2 coefficient added to the gradient before preconditioning (per group).
    :param params: parameters or param-group dicts to optimize, like any torch optimizer. The default is
        ``model.parameters()``. All of them must belong to ``model``. A Linear layer is preconditioned if its
        weight is in some group. Each parameter uses its own group's ``lr``, ``momentum``, ``weight_decay``
        and ``cold_lr``. Layers whose weights are added later with ``add_param_group`` get plain SGD.
    """

    def __init__(
        self,
        model: nn.Module,
        lr: float = 0.25,
        momentum: float = 0.9,
        damping: float = 0.01,
        kl_clip: float | None = 0.001,
        stats_decay: float = 0.99,
        Ts: int = 1,
        Tf: int = 1,
        cold_iters: int = 10,
        cold_lr: float | None = None,
        max_grad_norm: float | None = 0.5,
        weight_decay: float = 0.0,
        params: Iterable[nn.Parameter] | Iterable[dict[str, Any]] | None = None,
    ) -> None:
        if lr < 0.0:
            raise ValueError(f"Invalid learning rate: {lr}")
        if momentum < 0.0:
            raise ValueError(f"Invalid momentum: {momentum}")
        if damping < 0.0:
            raise ValueError(f"Invalid damping: {damping}")
        if kl_clip is not None and kl_clip <= 0.0:
            raise ValueError(f"Invalid kl_clip: {kl_clip} (use None to disable KL clipping)")
        if not 0.0 <= stats_decay < 1.0:
            raise ValueError(f"Invalid stats_decay: {stats_decay}, must be in [0, 1)")
        if Ts < 1 or Tf < 1:
            raise ValueError(f"Invalid periods Ts={Ts}, Tf={Tf}, must be >= 1")
        if cold_iters < 0:
            raise ValueError(f"Invalid cold_iters: {cold_iters}")
        if max_grad_norm is not None and max_grad_norm <= 0.0:
            raise ValueError(f"Invalid max_grad_norm: {max_grad_norm} (use None to disable clipping)")
        if weight_decay < 0.0:
            raise ValueError(f"Invalid weight_decay: {weight_decay}")

        defaults = {"lr": lr, "momentum": momentum, "weight_decay": weight_decay, "cold_lr": cold_lr}
        super().__init__(model.parameters() if params is None else params, defaults)

        self.damping = damping
        self.kl_clip = kl_clip
        self.stats_decay = stats_decay
        self.Ts = Ts
        self.Tf = Tf
        self.cold_iters = cold_iters
        self.max_grad_norm = max_grad_norm

        self._model = model
        self._param_names = {param: name for name, param in model.named_parameters()}
        optimized = {param for group in self.param_groups for param in group["params"]}
        foreign = [param for param in optimized if param not in self._param_names]
        if foreign:
            raise ValueError(f"KFAC got {len(foreign)} parameter(s) that do not belong to the model")

        self._layers: list[_KFACLayer] = []
        self._hook_handles: list[torch.utils.hooks.RemovableHandle] = []
        for name, module in model.named_modules():
            if not isinstance(module, nn.Linear) or module.weight not in optimized:
                continue
            if isinstance(module.weight, nn.parameter.UninitializedParameter):
                raise ValueError(f"Layer '{name}' has uninitialized (lazy) parameters; run a forward pass first")
            bias = module.bias if module.bias is not None and module.bias in optimized else None
            for other in self._layers:
                if other.weight is module.weight or (bias is not None and other.bias is bias):
                    raise ValueError(
                        f"Linear layers '{other.name}' and '{name}' share parameters (tied weights), which KFAC does "
                        "not support; calling one module several times is fine"
                    )
            self._layers.append(_KFACLayer(name=name, module=module, weight=module.weight, bias=bias))
            handle = module.register_forward_hook(_ForwardHook(self, name), with_kwargs=True)
            self._hook_handles.append(handle)

        self._steps = 0
        self._collecting = False
        self._collected: dict[str, list[tuple[torch.Tensor, torch.Tensor]]] = {}
        self.last_kl = math.nan
        self.last_scale = 1.0
        self.last_group_kl: list[float] = [math.nan] * len(self.param_groups)
        self.last_group_scale: list[float] = [1.0] * len(self.param_groups)
        self.last_grad_norm = math.nan

    # ------------------------------------------------------------------------------------------------ info

    @property
    def steps(self) -> int:
        """Number of :meth:`step` calls so far (restored by :meth:`load_state_dict`)."""
        return self._steps

    @property
    def layer_names(self) -> list[str]:
        """Names (module paths) of the preconditioned ``nn.Linear`` layers."""
        return [layer.name for layer in self._layers]

    @property
    def stats_due(self) -> bool:
        """Whether the next :meth:`accumulate_stats` block will update statistics (``steps % Ts == 0``).

        The caller can check this to skip building the fisher loss when ``Ts > 1``.
        """
        return self._steps % self.Ts == 0

    def factors(self, name: str) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """Current running factors ``(A, G)`` of a layer (float64, not copies; ``None`` before any stats).

        :param name: layer name as in :attr:`layer_names`.
        :return: the factors ``A`` (``in[+1] x in[+1]``) and ``G`` (``out x out``).
        """
        layer = self._layer(name)
        return layer.A, layer.G

    def remove_hooks(self) -> None:
        """Remove the forward hooks from the model. No further statistics can be collected after this."""
        for handle in self._hook_handles:
            handle.remove()
        self._hook_handles.clear()

    def _layer(self, name: str) -> _KFACLayer:
        for layer in self._layers:
            if layer.name == name:
                return layer
        raise KeyError(f"No K-FAC layer named '{name}'; layers: {self.layer_names}")

    # ------------------------------------------------------------------------------------------ statistics

    @contextmanager
    def accumulate_stats(self) -> Iterator[bool]:
        """Context in which a backward pass of the sampled-Fisher loss updates the K-FAC statistics.

        Usage: ``with opt.accumulate_stats(): fisher_loss.backward(retain_graph=True)``. On entry, the ``.grad``
        of every model parameter is set aside. On exit it is put back unchanged, so the Fisher backward
        leaves nothing in ``.grad``. Statistics are only updated when the block exits normally and
        :attr:`stats_due` is true. If the block raises, nothing changes.

        :return: (as the ``with`` target) whether this block updates statistics.
        """
        if self._collecting:
            raise RuntimeError("KFAC.accumulate_stats() blocks cannot be nested")
        due = self.stats_due
        group_params = [param for group in self.param_groups for param in group["params"]]
        params = list(dict.fromkeys([*self._model.parameters(), *group_params]))
        saved_grads = [param.grad for param in params]
        for param in params:
            param.grad = None
        self._collected = {}
        self._collecting = due
        try:
            yield due
            self._collecting = False
            if due:
                self._update_stats()
        finally:
            self._collecting = False
            self._collected = {}
            for param, grad in zip(params, saved_grads, strict=True):
                param.grad = grad

    @torch.no_grad()
    def _update_stats(self) -> None:
        for layer in self._layers:
            samples = self._collected.get(layer.name)
            if not samples:
                continue
            # Several calls of the same layer are stacked into one batch of N rows.
            # The outer products run in the model's precision (float32 halves their cost, the dominant one of
            # an update for wide layers); the factors are accumulated in float64.
            a_NI = torch.cat([a.reshape(-1, layer.module.in_features) for a, _ in samples])
            g_NO = torch.cat([g.reshape(-1, layer.module.out_features) for _, g in samples])
            n_rows = a_NI.shape[0]
            if n_rows == 0:
                continue
            if layer.bias is not None:
                a_NI = torch.cat([a_NI, a_NI.new_ones(n_rows, 1)], dim=1)
            # For a loss averaged over N rows, N * dL/ds is the per-sample gradient of the pre-activation.
            g_NO = g_NO * n_rows
            A_new = _symmetrized((a_NI.T @ a_NI).to(_FACTOR_DTYPE) / n_rows)
            G_new = _symmetrized((g_NO.T @ g_NO).to(_FACTOR_DTYPE) / n_rows)
            if not _all_finite(A_new, G_new):
                self._warn(f"non-finite curvature statistics for layer '{layer.name}'; skipping this stats update")
                continue
            if not layer.initialized or not _all_finite(layer.A, layer.G):
                if layer.initialized:
                    self._warn(
                        f"running factors of layer '{layer.name}' are non-finite; re-initializing them from the "
                        "current batch"
                    )
                layer.A, layer.G = A_new, G_new
                layer.clear_eigen()
            else:
                layer.A.mul_(self.stats_decay).add_(A_new, alpha=1.0 - self.stats_decay)
                layer.G.mul_(self.stats_decay).add_(G_new, alpha=1.0 - self.stats_decay)
                layer.eigen_current = False

    # ---------------------------------------------------------------------------------------- the update

    def _warn(self, message: str) -> None:
        warnings.warn(f"KFAC: {message}", RuntimeWarning, stacklevel=4)

    def _eigendecompose(self, layer: _KFACLayer) -> bool:
        """Recompute the eigendecompositions of a layer's factors. Returns whether they are usable."""
        layer.clear_eigen()
        assert layer.A is not None and layer.G is not None
        if not _all_finite(layer.A, layer.G):
            self._warn(f"non-finite Kronecker factor in layer '{layer.name}'; using the plain gradient this step")
            return False
        try:
            e_A, Q_A = torch.linalg.eigh(layer.A)
            e_G, Q_G = torch.linalg.eigh(layer.G)
        except RuntimeError as error:  # torch.linalg.LinAlgError is a RuntimeError
            self._warn(f"eigendecomposition failed for layer '{layer.name}' ({error}); using the plain gradient")
            return False
        if not _all_finite(e_A, Q_A, e_G, Q_G):
            self._warn(f"non-finite eigendecomposition for layer '{layer.name}'; using the plain gradient")
            return False
        layer.e_A, layer.Q_A = e_A.clamp_min(0.0), Q_A
        layer.e_G, layer.Q_G = e_G.clamp_min(0.0), Q_G
        layer.eigen_current = True
        return True

    def _precondition(self, layer: _KFACLayer, V_OI: torch.Tensor, refresh: bool) -> torch.Tensor | None:
        """Natural gradient ``(A ⊗ G + damping I)^{-1} vec(V)`` of a layer (in V's dtype), or ``None`` to fall
        back to the plain gradient."""
        if not layer.initialized:
            self._warn(
                f"no curvature statistics for layer '{layer.name}' (use accumulate_stats()); using the plain gradient"
            )
            return None
        if (refresh or layer.Q_A is None) and not self._eigendecompose(layer):
            return None
        assert layer.Q_A is not None and layer.e_A is not None and layer.Q_G is not None and layer.e_G is not None
        if layer.precond is None or layer.precond[3] != self.damping or layer.precond[0].dtype != V_OI.dtype:
            # the rotations and the damped inverse eigenvalues, in the gradient's dtype: computed once per
            # eigendecomposition rather than at every step (the factors themselves stay float64)
            inverse = 1.0 / (layer.e_G[:, None] * layer.e_A[None, :] + self.damping)
            dtype = V_OI.dtype
            layer.precond = (layer.Q_G.to(dtype), layer.Q_A.to(dtype), inverse.to(dtype), self.damping)
        Q_G, Q_A, inverse, _ = layer.precond
        nat_OI = Q_G @ ((Q_G.T @ V_OI @ Q_A) * inverse) @ Q_A.T
        if not _all_finite(nat_OI):
            self._warn(f"non-finite natural gradient for layer '{layer.name}'; using the plain gradient")
            return None
        return nat_OI

    def _apply(
        self, param: nn.Parameter, direction: torch.Tensor, lr: float, momentum: float, dampened: bool = True
    ) -> None:
        """Momentum update ``buf = momentum * buf + direction; p -= lr * (1 - momentum) * buf``; skipped if
        non-finite. The ``(1 - momentum)`` factor (OpenAI Baselines' K-FAC runs its momentum optimizer at
        ``lr * (1 - momentum)``) makes the steady-state step ``lr * direction``, so the KL clip bounds the
        step actually taken rather than a tenth of it. ``dampened=False`` drops it (Baselines' cold-start
        optimizer: ``p -= lr * buf``)."""
        state = self.state[param]
        if momentum != 0.0:
            buf = state.get("momentum_buffer")
            new_buf = direction.clone() if buf is None else buf * momentum + direction
            update = new_buf
        else:
            new_buf = None
            update = direction
        if not math.isfinite(lr) or not _all_finite(update):
            self._warn(f"non-finite update for parameter '{self._param_names.get(param, '?')}'; skipping it")
            return
        if new_buf is not None:
            state["momentum_buffer"] = new_buf
        param.add_(update, alpha=-lr * (1.0 - momentum) if dampened else -lr)

    def _gradients(self, clip: bool) -> tuple[dict[nn.Parameter, torch.Tensor], dict[nn.Parameter, dict[str, Any]]]:
        """Steps (1) and, with ``clip``, the cold phase's clipping: finite gradients, clipped to ``max_grad_norm``
        globally if ``clip``, plus weight decay.

        :return: the gradient of every parameter to update and the param group of each.
        """
        group_of: dict[nn.Parameter, dict[str, Any]] = {}
        grads: dict[nn.Parameter, torch.Tensor] = {}
        for group in self.param_groups:
            for param in group["params"]:
                if param.grad is None:
                    continue
                if param.grad.is_sparse:
                    raise RuntimeError("KFAC does not support sparse gradients")
                if not _all_finite(param.grad):
                    self._warn(
                        f"non-finite gradient for parameter '{self._param_names.get(param, '?')}'; "
                        "not updating it this step"
                    )
                    continue
                group_of[param] = group
                grads[param] = param.grad
        self.last_grad_norm = 0.0
        if grads:
            total_norm = torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in grads.values()]))
            self.last_grad_norm = float(total_norm)
            if clip and self.max_grad_norm is not None:
                clip_coef = torch.clamp(self.max_grad_norm / (total_norm + 1e-6), max=1.0)
                grads = {param: grad * clip_coef.to(grad.dtype) for param, grad in grads.items()}
        for param in grads:
            weight_decay = group_of[param]["weight_decay"]
            if weight_decay != 0.0:
                grads[param] = grads[param] + weight_decay * param
        return grads, group_of

    def _natural_grads(self, grads: dict[nn.Parameter, torch.Tensor]) -> dict[nn.Parameter, torch.Tensor]:
        """Step (3): natural gradients of the Linear layers; every other parameter keeps its plain gradient."""
        refresh = (self._steps - self.cold_iters) % self.Tf == 0
        directions = dict(grads)
        for layer in self._layers:
            if layer.weight not in grads:
                continue  # no (finite) weight gradient: the bias, if any, keeps its plain gradient
            bias_grad = None if layer.bias is None else grads.get(layer.bias)
            if layer.bias is not None and bias_grad is None and layer.bias.grad is not None:
                continue  # the bias gradient was dropped as non-finite: the weight keeps its plain gradient
            V_OI = grads[layer.weight]
            if layer.bias is not None:
                # A bias without gradient contributes a zero column (and is not updated).
                b_O = V_OI.new_zeros(V_OI.shape[0]) if bias_grad is None else bias_grad.to(V_OI.dtype)
                V_OI = torch.cat([V_OI, b_O[:, None]], dim=1)
            if not bool(V_OI.any()):
                # A zero gradient (e.g. an actor whose loss weight is 0 during MACK's critic warm-up) has a zero natural
                # gradient: its direction stays the plain (zero) gradient and no eigendecomposition is spent on it. A
                # refresh it skips is made up at the layer's next use (its eigenbases are dropped).
                if refresh:
                    layer.clear_eigen()
                continue
            nat_OI = self._precondition(layer, V_OI, refresh)
            if nat_OI is None:
                continue
            directions[layer.weight] = nat_OI[:, : layer.module.in_features].to(layer.weight.dtype)
            if layer.bias is not None and bias_grad is not None:
                directions[layer.bias] = nat_OI[:, -1].to(layer.bias.dtype)
        return directions

    @torch.no_grad()
    def step(self, closure: Callable[[], float] | None = None) -> float | None:  # type: ignore[override]
        """Do one K-FAC (or, during the cold phase, momentum-SGD) update from the parameters' ``.grad``.

        :param closure: optional closure that re-evaluates the model and returns the loss.
        :return: the closure's loss, if given.
        """
        loss = None
        if closure is not None:
            with torch.enable_grad():
                loss = closure()

        cold = self._steps < self.cold_iters
        grads, group_of = self._gradients(clip=cold)

        # (2) Cold start: plain momentum SGD on the clipped gradient (Baselines' separate cold optimizer).
        if cold:
            for param, grad in grads.items():
                group = group_of[param]
                lr = group["lr"] if group["cold_lr"] is None else group["cold_lr"]
                self._apply(param, grad, lr, group["momentum"], dampened=False)
            self.last_kl = math.nan
            self.last_scale = 1.0
            self.last_group_kl = [math.nan] * len(self.param_groups)
            self.last_group_scale = [1.0] * len(self.param_groups)
            self._steps += 1
            return loss
        if self._steps == self.cold_iters and self.cold_iters > 0:
            for group in self.param_groups:
                for param in group["params"]:
                    self.state[param].pop("momentum_buffer", None)

        directions = self._natural_grads(grads)

        # (4) KL clipping, vFv = sum_p lr_p^2 <nat_p, grad_p>, per KL block: the param groups without their own
        # "kl_clip" form one block (Baselines' joint clip), each group with one is a block of its own.
        block_of = [
            ("joint", self.kl_clip) if "kl_clip" not in group else (i, group["kl_clip"])
            for i, group in enumerate(self.param_groups)
        ]
        index_of = {id(group): i for i, group in enumerate(self.param_groups)}
        vFv: dict[Any, float] = {key: 0.0 for key, _ in block_of}
        for param, direction in directions.items():
            group = group_of[param]
            inner = float(torch.dot(direction.flatten().to(_FACTOR_DTYPE), grads[param].flatten().double()))
            vFv[block_of[index_of[id(group)]][0]] += group["lr"] ** 2 * inner
        scales: dict[Any, float] = {}
        for key, kl_clip in block_of:
            scales[key] = 1.0
            if kl_clip is not None and vFv[key] > 0.0:
                scales[key] = min(1.0, math.sqrt(kl_clip / vFv[key])) if math.isfinite(vFv[key]) else 0.0
        self.last_kl = sum(vFv.values())
        self.last_scale = min(scales.values())
        self.last_group_kl = [vFv[key] for key, _ in block_of]
        self.last_group_scale = [scales[key] for key, _ in block_of]

        # (5) Momentum update with the scaled natural gradient.
        for param, direction in directions.items():
            group = group_of[param]
            scale = scales[block_of[index_of[id(group)]][0]]
            self._apply(param, direction * scale if scale != 1.0 else direction, group["lr"], group["momentum"])
        self._steps += 1
        return loss

    # ---------------------------------------------------------------------------------------- state dict

    def state_dict(self) -> dict[str, Any]:
        """Torch's optimizer state (momentum buffers, param groups) plus the K-FAC state under ``"kfac"``.

        The K-FAC state holds what resuming needs and nothing more: the step counter and, per layer (keyed by
        module path), the upper triangles of ``A`` and ``G`` (``"A_triu"``, ``"G_triu"``: the factors are exactly
        symmetric), whether the stats are initialized, and the layer shape and bias flag (checked by
        :meth:`load_state_dict`). The eigenbases and eigenvalues are left out when they are those of the current
        factors (always so between MACK updates, since ``Tf=1`` refreshes them at every step), and
        :meth:`load_state_dict` recomputes them with the same ``eigh``; only stale ones (``Tf > 1``, factors
        updated since) are stored, as ``Q_A``, ``e_A``, ``Q_G``, ``e_G``. Either way a resumed run is bit-identical.
        """
        state = super().state_dict()
        layers = {}
        for layer in self._layers:
            entry: dict[str, Any] = {
                "initialized": layer.initialized,
                "has_bias": layer.bias is not None,
                "shape": (layer.module.out_features, layer.module.in_features),
                "A_triu": None if layer.A is None else _triangle(layer.A.detach()),
                "G_triu": None if layer.G is None else _triangle(layer.G.detach()),
                "eigen": "none" if layer.Q_A is None else "current" if layer.eigen_current else "stored",
            }
            if entry["eigen"] == "stored":
                for key in ("Q_A", "e_A", "Q_G", "e_G"):
                    entry[key] = getattr(layer, key).detach().clone()
            layers[layer.name] = entry
        state["kfac"] = {"steps": self._steps, "layers": layers}
        return state

    def _full_entry(self, layer: _KFACLayer, entry: dict[str, Any]) -> dict[str, Any]:
        """A saved layer entry, checked against the layer, as full factors and eigendecompositions (``None`` where
        absent) plus ``"eigen"`` (``"current"``: recompute them). Reads both :meth:`state_dict`'s format and the
        earlier one that stored full factors and every eigendecomposition."""
        if bool(entry["has_bias"]) != (layer.bias is not None):
            raise ValueError(
                f"KFAC state dict layer '{layer.name}': has_bias={entry['has_bias']} but the optimizer's layer "
                f"has has_bias={layer.bias is not None}"
            )
        shape = (layer.module.out_features, layer.module.in_features)
        if tuple(entry["shape"]) != shape:
            raise ValueError(
                f"KFAC state dict layer '{layer.name}': shape (out, in) = {tuple(entry['shape'])}, expected {shape}"
            )
        a_dim, g_dim = layer.a_dim, layer.g_dim
        full: dict[str, Any] = {"initialized": entry["initialized"]}
        if "A_triu" in entry:
            for key, n in (("A", a_dim), ("G", g_dim)):
                values = entry[f"{key}_triu"]
                if values is not None and tuple(values.shape) != (n * (n + 1) // 2,):
                    raise ValueError(
                        f"KFAC state dict layer '{layer.name}': '{key}_triu' has shape {tuple(values.shape)}, "
                        f"expected ({n * (n + 1) // 2},)"
                    )
                full[key] = None if values is None else _from_triangle(values.to(_FACTOR_DTYPE), n)
            full["eigen"] = entry["eigen"]
            for key in ("Q_A", "e_A", "Q_G", "e_G"):
                full[key] = entry.get(key) if entry["eigen"] == "stored" else None
        else:
            full.update({key: entry[key] for key in _FACTOR_KEYS})
            full["eigen"] = "stored" if entry["Q_A"] is not None else "none"
        expected_shapes = {
            "A": (a_dim, a_dim),
            "G": (g_dim, g_dim),
            "Q_A": (a_dim, a_dim),
            "e_A": (a_dim,),
            "Q_G": (g_dim, g_dim),
            "e_G": (g_dim,),
        }
        for key, expected in expected_shapes.items():
            value = full[key]
            if value is not None and tuple(value.shape) != expected:
                raise ValueError(
                    f"KFAC state dict layer '{layer.name}': '{key}' has shape {tuple(value.shape)}, expected {expected}"
                )
        return full

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Load a state dict made by :meth:`state_dict` of a KFAC on a model with the same Linear layers.

        :param state_dict: the state to load.
        :raises ValueError: if the state is not a KFAC state or its layers (names, bias, shapes) do not match.
        """
        if "kfac" not in state_dict:
            raise ValueError("Not a KFAC state dict: missing the 'kfac' entry")
        kfac_state = state_dict["kfac"]
        saved_layers: dict[str, dict[str, Any]] = kfac_state["layers"]
        names = self.layer_names
        missing = [name for name in names if name not in saved_layers]
        unexpected = [name for name in saved_layers if name not in names]
        if missing or unexpected:
            raise ValueError(
                "KFAC state dict does not match this optimizer's Linear layers: "
                f"missing {missing}, unexpected {unexpected} (optimizer layers: {names})"
            )
        entries = {layer.name: self._full_entry(layer, saved_layers[layer.name]) for layer in self._layers}
        torch_state = {key: value for key, value in state_dict.items() if key != "kfac"}
        super().load_state_dict(torch_state)
        for layer in self._layers:
            entry = entries[layer.name]
            device = layer.weight.device
            for key in _FACTOR_KEYS:
                value = entry[key]
                setattr(layer, key, None if value is None else value.detach().to(device, _FACTOR_DTYPE).clone())
            layer.precond = None
            layer.eigen_current = False
            if not entry["initialized"]:
                layer.A = layer.G = None
                layer.clear_eigen()
            elif entry["eigen"] == "current":
                self._eigendecompose(layer)  # the same eigh of the same factors as before the save
        self._steps = int(kfac_state["steps"])
