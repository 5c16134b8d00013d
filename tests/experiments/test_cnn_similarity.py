"""The paper's CNN map similarity with torchvision's models and small generated checkpoints.

The ImageNet weights are not here: each test writes a randomly initialised checkpoint (half
precision, seeded) under the standard file name into a temporary torch hub cache.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="the CNN map similarity needs torch: `make setup`")
try:
    import torchvision
except (ImportError, RuntimeError) as exc:  # PyPI's torchvision beside another torch fails on import
    pytest.skip(
        f"torchvision not usable ({exc}); the CNN map similarity needs the pair `make setup` installs "
        "(torch==2.14.1 torchvision==0.29.1); `make setup LIGHT=1` leaves it out",
        allow_module_level=True,
    )

from explorl.core.errors import ExplorlError  # noqa: E402
from explorl.experiments.cnn_similarity import CnnSimilarity, build, weights_file  # noqa: E402


@pytest.fixture
def hub(tmp_path: Path) -> Path:
    old = torch.hub.get_dir()
    torch.hub.set_dir(str(tmp_path / "hub"))
    yield tmp_path / "hub"
    torch.hub.set_dir(old)


def _checkpoint(model: str) -> None:
    torch.manual_seed(0)
    ctor = getattr(torchvision.models, model)
    kw = {"aux_logits": True, "init_weights": True} if model == "inception_v3" else {}
    net = ctor(weights=None, **kw)
    path = weights_file(model)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({k: v.half() if v.is_floating_point() else v for k, v in net.state_dict().items()}, path)


def _maps() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a = np.full((120, 160, 3), 150, np.uint8)
    a[20:100, 20:140] = 254
    a[20:24, 20:140] = 20
    a[60:100, 80:84] = 20
    b = a.copy()
    b[20:100, 100:140] = 150  # a part unexplored
    c = np.random.default_rng(0).integers(0, 255, a.shape).astype(np.uint8)
    return a, b, c


UNPOOLED = {"resnet50": 2048 * 7 * 7, "vgg16": 512 * 7 * 7, "inception_v3": 2048 * 8 * 8}


@pytest.mark.parametrize("model", ["resnet50", "inception_v3", "vgg16"])
def test_similarity_of_a_map_with_itself_is_100_and_below_for_other_maps(hub: Path, model: str) -> None:
    from explorl.experiments.cnn_similarity import features

    _checkpoint(model)
    cnn = CnnSimilarity((model,))
    a, b, c = _maps()
    # the top is cut off: un-pooled feature maps of the model's input size (299 or 224 px)
    assert features(cnn.models[model], model, a).shape == (UNPOOLED[model],)
    assert cnn.score(a, a)[model] == pytest.approx(100.0, abs=1e-3)
    near, noise = cnn.score(a, b)[model], cnn.score(a, c)[model]
    assert near < 99.99 and noise < 99.99
    assert cnn.score(b, a)[model] == pytest.approx(near, abs=1e-6)  # symmetric


def test_missing_weights_say_which_file_and_where(hub: Path) -> None:
    with pytest.raises(ExplorlError, match=r"resnet50: ImageNet weights not found at .*resnet50-.*\.pth"):
        build("resnet50")
    bad = weights_file("vgg16")
    bad.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"nothing": torch.zeros(1)}, bad)
    with pytest.raises(ExplorlError, match="not the vgg16 weights"):
        build("vgg16")


def test_the_report_section_scores_every_finished_map_against_the_truth(hub: Path, tmp_path: Path) -> None:
    from explorl.experiments.report import cnn_section
    from explorl.experiments.runner import ExperimentSpec, run_experiment
    from explorl.store.db import Store
    from explorl.world.map_io import save_map

    from ..worlds import two_rooms

    save_map(two_rooms().truth, tmp_path / "map.yaml")
    _checkpoint("resnet50")
    spec = ExperimentSpec(
        "cnn", str(tmp_path / "map.yaml"), ("nearest",), (2,), perfect_slam=True, budget_s=300.0
    )
    with Store(tmp_path / "db.sqlite") as store:
        run_experiment(spec, store, tmp_path / "art", workers=1)
    assert (tmp_path / "art" / "reference.png").exists()
    title, body = cnn_section(spec, tmp_path / "art", ("resnet50",))
    assert "CNN" in title
    row = next(line for line in body.splitlines() if line.startswith("| nearest"))
    score = float(row.split("|")[2].split()[0])
    assert 0.0 < score < 100.0
