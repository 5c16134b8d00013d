"""The paper's map similarity: ImageNet CNN features of two map pictures, cosine similarity x 100.

InceptionV3 at 299 px, VGG16 and ResNet50 at 224 px, each without its top (VGG16's ``features``,
ResNet50 through ``layer4``, InceptionV3 through ``Mixed_7c``), the un-pooled feature maps flattened;
>= 75 counts as similar. torchvision's own model definitions (the ``similarity`` extra); the ImageNet
weights are read from the standard torch hub cache (``torch.hub.get_dir()/checkpoints``) and never
downloaded: a missing file is an error that says which file and where.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import numpy as np

from explorl.core.errors import ExplorlError

MODELS = ("inception_v3", "vgg16", "resnet50")
SIZES = {"inception_v3": 299, "vgg16": 224, "resnet50": 224}
SIMILAR_THRESHOLD = 75.0
INCEPTION_LAYERS = (
    *("Conv2d_1a_3x3", "Conv2d_2a_3x3", "Conv2d_2b_3x3", "maxpool1", "Conv2d_3b_1x1", "Conv2d_4a_3x3"),
    *("maxpool2", "Mixed_5b", "Mixed_5c", "Mixed_5d", "Mixed_6a", "Mixed_6b", "Mixed_6c", "Mixed_6d"),
    *("Mixed_6e", "Mixed_7a", "Mixed_7b", "Mixed_7c"),
)
"""InceptionV3 up to its last mixed block (its top: pooling, dropout, fc)"""
_MEAN = np.array([0.485, 0.456, 0.406], np.float32)
_STD = np.array([0.229, 0.224, 0.225], np.float32)


def _torchvision() -> Any:
    try:
        import torchvision
    except (ImportError, RuntimeError) as exc:  # RuntimeError: a torchvision built for another torch
        raise ExplorlError(
            "CNN map similarity needs torchvision: pip install 'explorl[similarity]' "
            f"(on these machines torch==2.14.1 torchvision==0.29.1) ({exc.__class__.__name__}: {exc})"
        ) from None
    return torchvision


def weights_file(model: str) -> Path:
    """Where the ImageNet weights of ``model`` must be (torchvision's file name in the hub cache)."""
    import torch

    tv = _torchvision()
    enum = {
        "vgg16": tv.models.VGG16_Weights.IMAGENET1K_V1,
        "resnet50": tv.models.ResNet50_Weights.IMAGENET1K_V1,
        "inception_v3": tv.models.Inception_V3_Weights.IMAGENET1K_V1,
    }[model]
    return Path(torch.hub.get_dir()) / "checkpoints" / Path(urlparse(enum.url).path).name


def build(model: str) -> Any:
    """The torchvision network with its ImageNet weights from the hub cache, in eval mode."""
    import torch

    if model not in MODELS:
        raise ExplorlError(f"similarity model: unknown {model!r}; choose from {', '.join(MODELS)}")
    tv = _torchvision()
    path = weights_file(model)
    if not path.exists():
        raise ExplorlError(
            f"{model}: ImageNet weights not found at {path}; copy the file there (it is torchvision's "
            f"download of the {model} IMAGENET1K_V1 weights) or set TORCH_HOME"
        )
    if model == "vgg16":
        net = tv.models.vgg16(weights=None)
    elif model == "resnet50":
        net = tv.models.resnet50(weights=None)
    else:
        net = tv.models.inception_v3(weights=None, aux_logits=True, init_weights=False, transform_input=True)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
        net.load_state_dict(state)
    except (RuntimeError, KeyError, ValueError, EOFError) as exc:
        raise ExplorlError(f"{path}: not the {model} weights ({exc.__class__.__name__})") from None
    return net.eval()


def features(net: Any, model: str, image: np.ndarray) -> np.ndarray:
    """Flattened un-pooled features of an RGB uint8 image [H, W, 3]."""
    import torch
    from PIL import Image

    size = SIZES[model]
    img = Image.fromarray(np.ascontiguousarray(image[..., :3]).astype(np.uint8)).resize(
        (size, size), Image.Resampling.BILINEAR
    )
    x = (np.asarray(img, np.float32) / 255.0 - _MEAN) / _STD
    t = torch.from_numpy(x.transpose(2, 0, 1).copy())[None]
    with torch.no_grad():
        if model == "vgg16":
            z = net.features(t)
        elif model == "resnet50":
            z = t
            for name in ("conv1", "bn1", "relu", "maxpool", "layer1", "layer2", "layer3", "layer4"):
                z = getattr(net, name)(z)
        else:
            z = net._transform_input(t)
            for name in INCEPTION_LAYERS:
                z = getattr(net, name)(z)
    return z.numpy().ravel().astype(np.float64)


class CnnSimilarity:
    """Cosine similarity x 100 of two map pictures' features, for each of ``models`` (built once)."""

    def __init__(self, models: tuple[str, ...] = MODELS) -> None:
        self.models = {m: build(m) for m in models}

    def score(self, a: np.ndarray, b: np.ndarray) -> dict[str, float]:
        out = {}
        for name, net in self.models.items():
            fa, fb = features(net, name, a), features(net, name, b)
            den = float(np.linalg.norm(fa) * np.linalg.norm(fb))
            out[name] = 100.0 * float(fa @ fb) / den if den > 0 else 0.0
        return out
