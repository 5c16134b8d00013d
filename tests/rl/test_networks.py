"""The paper's networks and state encoding."""

from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from explorl.core.errors import ConfigError  # noqa: E402
from explorl.rl.encoding import STATE_DIM, encode  # noqa: E402
from explorl.rl.networks import ALGOS, make_network, masked_argmax, n_parameters  # noqa: E402
from explorl.store import CandidateRow, DecisionRow  # noqa: E402


@pytest.mark.parametrize(
    ("algo", "params"), [("dqn", 13642), ("ddqn", 13642), ("dueling_dqn", 21963), ("dueling_ddqn", 17515)]
)
def test_parameter_counts_match_the_paper(algo: str, params: int) -> None:
    net = make_network(algo)
    assert n_parameters(net) == params
    out = net(torch.zeros(3, STATE_DIM))
    assert out.shape == (3, 10)


def test_dueling_heads_average_out_the_advantage() -> None:
    torch.manual_seed(0)
    net = make_network("dueling_ddqn")
    x = torch.randn(4, STATE_DIM)
    q = net(x)
    v = net.value(net.shared(x))
    assert torch.allclose(q.mean(dim=-1, keepdim=True), v, atol=1e-5)


def test_unknown_algo() -> None:
    with pytest.raises(ConfigError, match="algo: unknown 'ppo'"):
        make_network("ppo")
    assert set(ALGOS) == {"dqn", "ddqn", "dueling_dqn", "dueling_ddqn"}


def test_masked_argmax_never_picks_padding() -> None:
    q = torch.tensor([[1.0, 5.0, 9.0], [3.0, 2.0, 1.0]])
    mask = torch.tensor([[True, True, False], [False, True, True]])
    assert masked_argmax(q, mask).tolist() == [1, 1]


def _decision() -> DecisionRow:
    cands = (
        CandidateRow(3.0, 1.0, 50.0),
        CandidateRow(-1.0, 2.0, 500.0),
        CandidateRow(0.5, -4.0, 120.0),
    )
    return DecisionRow(10.0, 1.0, 1.0, math.pi / 2, cands, 1)


def test_state_is_sorted_by_utility_and_padded() -> None:
    raw, mask, order = encode(_decision(), normalise=False)
    assert raw.shape == (36,) and raw.dtype == np.float32
    assert order == [1, 2, 0]
    assert mask.tolist() == [True] * 3 + [False] * 7
    np.testing.assert_allclose(raw[:2], [1.0, 1.0])
    np.testing.assert_allclose(raw[2:6], [0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)], atol=1e-6)
    np.testing.assert_allclose(raw[6:12], [-1.0, 2.0, 0.5, -4.0, 3.0, 1.0])
    assert np.all(raw[12:26] == 0.0)  # padding slots [0, 0]
    np.testing.assert_allclose(raw[26:29], [500.0, 120.0, 50.0])
    norm, _, _ = encode(_decision())
    np.testing.assert_allclose(norm[6:8], [-2.0, 1.0])  # relative to the robot
    np.testing.assert_allclose(norm[26:29], [1.0, 0.24, 0.1], rtol=1e-6)
