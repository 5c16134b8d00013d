"""The paper formulation's training loop compiled with numba (the default backend of ``train_paper``).

The paper's networks are tiny (13-22 k parameters) and its default batch is one row, so PyTorch spends
nearly all of a step in per-call overhead. Here a network is a flat parameter vector plus a layer
table, and one numba call runs a whole epoch: epsilon-greedy action, reward, replay write, batch
draw, TD target (DQN or Double DQN), forward, backward and Adam, for every row. The random numbers
are drawn per epoch from the trainer's numpy generator, so a seed gives one result. The weights
start as PyTorch's initialisation of the same seed and are copied back into the torch module at the
end, so saving, loading, accuracy and the selector are shared with the torch backend (kept as the
reference; a test checks gradients and Adam steps against it).
"""

from __future__ import annotations

import numba as nb
import numpy as np
import torch
from torch import nn

from explorl.rl.networks import MLPQ, DuelingQ


def layer_table(net: nn.Module) -> tuple[list[nn.Linear], np.ndarray, int, int]:
    """(linear layers in table order, table [L, 5] = (in, out, weight offset, bias offset, relu),
    trunk layer count, value-head layer count (0: no dueling))."""
    if isinstance(net, MLPQ):
        trunk = [m for m in net.net if isinstance(m, nn.Linear)]
        value: list[nn.Linear] = []
        adv: list[nn.Linear] = []
    elif isinstance(net, DuelingQ):
        trunk = [m for m in net.shared if isinstance(m, nn.Linear)]
        value = [m for m in net.value if isinstance(m, nn.Linear)]
        adv = [m for m in net.advantage if isinstance(m, nn.Linear)]
    else:
        raise TypeError(f"no compiled form for {type(net).__name__}")
    layers = trunk + value + adv
    rows = []
    off = 0
    for i, lin in enumerate(layers):
        n_in, n_out = lin.in_features, lin.out_features
        last_of_group = (
            (not value and i == len(trunk) - 1) or i == len(trunk) + len(value) - 1 or i == len(layers) - 1
        )
        rows.append((n_in, n_out, off, off + n_in * n_out, 0 if last_of_group else 1))
        off += n_in * n_out + n_out
    return layers, np.array(rows, np.int64), len(trunk), len(value)


def flatten(layers: list[nn.Linear], table: np.ndarray) -> np.ndarray:
    theta = np.zeros(int(table[-1, 3] + table[-1, 1]), np.float64)
    for lin, (n_in, n_out, w, b, _) in zip(layers, table, strict=True):
        theta[w : w + n_in * n_out] = lin.weight.detach().double().numpy().ravel()
        theta[b : b + n_out] = lin.bias.detach().double().numpy()
    return theta


def unflatten(theta: np.ndarray, layers: list[nn.Linear], table: np.ndarray) -> None:
    with torch.no_grad():
        for lin, (n_in, n_out, w, b, _) in zip(layers, table, strict=True):
            lin.weight.copy_(torch.from_numpy(theta[w : w + n_in * n_out].reshape(n_out, n_in)))
            lin.bias.copy_(torch.from_numpy(theta[b : b + n_out]))


@nb.njit(cache=True, fastmath=True)
def _dense(theta, row, x, out):  # type: ignore[no-untyped-def]
    n_in, n_out, w, b, relu = row[0], row[1], row[2], row[3], row[4]
    for o in range(n_out):
        s = theta[b + o]
        base = w + o * n_in
        for i in range(n_in):
            s += theta[base + i] * x[i]
        out[o] = s if (relu == 0 or s > 0.0) else 0.0


@nb.njit(cache=True)
def forward(theta, table, n_trunk, n_val, x, acts, outs, q):  # type: ignore[no-untyped-def]
    """Forward with every layer's input in ``acts[l]`` and output in ``outs[l]`` (for backward)."""
    n_layers = table.shape[0]
    acts[0, : x.shape[0]] = x
    for li in range(n_layers):
        if li == n_trunk or (n_val > 0 and li == n_trunk + n_val):
            w_in = table[li, 0]
            acts[li, :w_in] = outs[n_trunk - 1, :w_in]
        elif li > 0:
            w_in = table[li, 0]
            acts[li, :w_in] = outs[li - 1, :w_in]
        _dense(theta, table[li], acts[li], outs[li])
    k_out = q.shape[0]
    if n_val == 0:
        q[:] = outs[n_trunk - 1, :k_out]
        return
    v = outs[n_trunk + n_val - 1, 0]
    a = outs[n_layers - 1]
    mean = 0.0
    for k in range(k_out):
        mean += a[k]
    mean /= k_out
    for k in range(k_out):
        q[k] = v + a[k] - mean


@nb.njit(cache=True, fastmath=True)
def _back_dense(theta, grad, row, x, out, d_out, d_in):  # type: ignore[no-untyped-def]
    """Backward through one layer: d_out is dL/d(output), overwritten by the ReLU mask; adds the
    parameter gradients and writes dL/d(input) into d_in."""
    n_in, n_out, w, b, relu = row[0], row[1], row[2], row[3], row[4]
    for i in range(n_in):
        d_in[i] = 0.0
    for o in range(n_out):
        g = d_out[o]
        if relu == 1 and out[o] <= 0.0:
            g = 0.0
        if g == 0.0:
            continue
        grad[b + o] += g
        base = w + o * n_in
        for i in range(n_in):
            grad[base + i] += g * x[i]
            d_in[i] += g * theta[base + i]


@nb.njit(cache=True)
def backward(theta, grad, table, n_trunk, n_val, acts, outs, dq, dbuf, dtrunk):  # type: ignore[no-untyped-def]
    """Add dL/dtheta for dL/dq = ``dq`` after a ``forward`` of the same state (``dbuf``, ``dtrunk``:
    scratch of ``forward``'s shape)."""
    n_layers = table.shape[0]
    k_out = dq.shape[0]
    trunk_w = table[n_trunk - 1, 1]
    for i in range(trunk_w):
        dtrunk[i] = 0.0
    if n_val == 0:
        dbuf[n_trunk - 1, :k_out] = dq
    else:
        s = 0.0
        for k in range(k_out):
            s += dq[k]
        # Q_k = V + A_k - mean(A): dL/dV = sum dq, dL/dA_j = dq_j - sum(dq) / K
        dbuf[n_trunk + n_val - 1, 0] = s
        for k in range(k_out):
            dbuf[n_layers - 1, k] = dq[k] - s / k_out
        for li in range(n_layers - 1, n_trunk - 1, -1):
            head_start = li == n_trunk or li == n_trunk + n_val
            tmp = dbuf[n_layers]  # scratch row
            _back_dense(theta, grad, table[li], acts[li], outs[li], dbuf[li], tmp)
            if head_start:
                for i in range(trunk_w):
                    dtrunk[i] += tmp[i]
            else:
                dbuf[li - 1, : table[li, 0]] = tmp[: table[li, 0]]
        dbuf[n_trunk - 1, :trunk_w] = dtrunk[:trunk_w]
    for li in range(n_trunk - 1, -1, -1):
        tmp = dbuf[n_layers]
        _back_dense(theta, grad, table[li], acts[li], outs[li], dbuf[li], tmp)
        if li > 0:
            dbuf[li - 1, : table[li, 0]] = tmp[: table[li, 0]]


@nb.njit(cache=True, fastmath=True)
def adam(theta, grad, m, v, t, lr, b1, b2, eps):  # type: ignore[no-untyped-def]
    """torch.optim.Adam's update (no weight decay), step count ``t`` starting at 1, with subnormal
    moments flushed to zero."""
    c1 = 1.0 - b1**t
    c2 = 1.0 - b2**t
    for i in range(theta.shape[0]):
        g = grad[i]
        mi = b1 * m[i] + (1.0 - b1) * g
        vi = b2 * v[i] + (1.0 - b2) * g * g
        # a parameter behind a dead ReLU has g = 0 and its moments decay geometrically into
        # subnormal floats, which are ~100x slower to compute with; below these bounds the update is
        # < 1e-20 lr, so flush them (torch's Adam does not; the losses agree to 1e-7)
        if abs(mi) < 1e-30:
            mi = 0.0
        if vi < 1e-150:
            vi = 0.0
        m[i] = mi
        v[i] = vi
        theta[i] -= lr * (mi / c1) / (np.sqrt(vi / c2) + eps)


@nb.njit(cache=True)
def _masked_argmax(q, mask):  # type: ignore[no-untyped-def]
    best = -1
    bv = -np.inf
    for k in range(q.shape[0]):
        if mask[k] and q[k] > bv:
            bv = q[k]
            best = k
    return 0 if best < 0 else best


@nb.njit(cache=True)
def train_epoch(  # type: ignore[no-untyped-def]
    theta,
    theta_t,
    m,
    v,
    adam_t,
    table,
    n_trunk,
    n_val,
    states,
    masks,
    best,
    next_states,
    next_masks,
    done,
    r_idx,
    r_act,
    r_rew,
    rep_state,
    u_eps,
    a_rand,
    u_pick,
    eps,
    eps_decay,
    eps_min,
    per_step,
    gamma,
    double,
    penalty,
    lr,
    lr_end,
    total_updates,
):
    """One epoch over every row; returns (summed loss, epsilon, Adam step count). ``rep_state`` holds
    (replay fill, replay head); the learning rate goes linearly from ``lr`` to ``lr_end`` over
    ``total_updates`` steps."""
    n_layers = table.shape[0]
    width = 1
    for li in range(n_layers):
        width = max(width, table[li, 0], table[li, 1])
    acts = np.zeros((n_layers + 1, width))
    outs = np.zeros((n_layers + 1, width))
    dbuf = np.zeros((n_layers + 1, width))
    dtrunk = np.zeros(width)
    k_out = masks.shape[1]
    q = np.zeros(k_out)
    q2 = np.zeros(k_out)
    dq = np.zeros(k_out)
    grad = np.zeros(theta.shape[0])
    cap = r_idx.shape[0]
    batch = u_pick.shape[1]
    total = 0.0
    for i in range(states.shape[0]):
        if u_eps[i] < eps:
            a = a_rand[i]
        else:
            forward(theta, table, n_trunk, n_val, states[i], acts, outs, q)
            a = _masked_argmax(q, masks[i])
        if not masks[i, a]:
            r = -penalty
        elif a == best[i]:
            r = 1.0
        else:
            r = 0.0
        head = rep_state[1]
        r_idx[head] = i
        r_act[head] = a
        r_rew[head] = r
        rep_state[1] = (head + 1) % cap
        rep_state[0] = min(rep_state[0] + 1, cap)
        grad[:] = 0.0
        loss = 0.0
        for bi in range(batch):
            j = min(int(u_pick[i, bi] * rep_state[0]), rep_state[0] - 1)
            row = r_idx[j]
            # TD target
            y = r_rew[j]
            if not done[row]:
                forward(theta_t, table, n_trunk, n_val, next_states[row], acts, outs, q2)
                if double:
                    forward(theta, table, n_trunk, n_val, next_states[row], acts, outs, q)
                    an = _masked_argmax(q, next_masks[row])
                else:
                    an = _masked_argmax(q2, next_masks[row])
                y += gamma * q2[an]
            forward(theta, table, n_trunk, n_val, states[row], acts, outs, q)
            err = q[r_act[j]] - y
            loss += err * err
            dq[:] = 0.0
            dq[r_act[j]] = 2.0 * err / batch
            backward(theta, grad, table, n_trunk, n_val, acts, outs, dq, dbuf, dtrunk)
        adam_t += 1
        frac = min(1.0, (adam_t - 1) / max(total_updates, 1))
        adam(theta, grad, m, v, adam_t, lr + frac * (lr_end - lr), 0.9, 0.999, 1e-8)
        total += loss / batch
        if per_step:
            eps = max(eps_min, eps * (1.0 - eps_decay))
    return total, eps, adam_t
