#!/usr/bin/python3
"""PyTorch peer of benchmarks/image_encoder_bench --encoder cnn: Diffusion Policy's visual
encoder (torchvision's ResNet-18 layout with GroupNorm(channels // 16) in place of BatchNorm,
robomimic's spatial softmax, a Linear to the features; the classes of the golden-fixture script
tests/golden/make_nn_fixtures.py at a configurable width), one per camera, the same flags, the
same measurements and JSON keys.

Run with Debian's python3-torch:  /usr/bin/python3 benchmarks/image_encoder_peer_torch.py --threads 2
"""
import argparse
import json
import os
import sys

import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests", "golden"))
sys.path.insert(0, HERE)
from make_nn_fixtures import ResNet18Encoder  # noqa: E402
from unet1d_peer_torch import median_ms  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--encoder", default="cnn", choices=["cnn"])
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--steps", type=int, default=2)
    p.add_argument("--cameras", type=int, default=2)
    p.add_argument("--size", type=int, default=76)
    p.add_argument("--base-width", type=int, default=64)
    p.add_argument("--channels-per-group", type=int, default=16, choices=[16])
    p.add_argument("--feature-dim", type=int, default=64)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--warmup", type=int, default=2)
    p.add_argument("--repeats", type=int, default=7)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    nets = [ResNet18Encoder(feature_dim=a.feature_dim, base_width=a.base_width)
            for _ in range(a.cameras)]
    train_images = [torch.rand(a.batch * a.steps, 3, a.size, a.size) for _ in nets]
    one = [torch.rand(a.steps, 3, a.size, a.size) for _ in nets]
    weights = []

    def train_step():
        features = torch.cat([net(x) for net, x in zip(nets, train_images)], 1)
        if not weights:
            weights.append(torch.randn_like(features))
        for net in nets:
            net.zero_grad(set_to_none=True)
        (features * weights[0]).sum().backward()

    def infer():
        with torch.no_grad():
            torch.cat([net(x) for net, x in zip(nets, one)], 1)

    train_ms = median_ms(a.warmup, a.repeats, train_step)
    infer_ms = median_ms(a.warmup, a.repeats, infer)
    print(json.dumps({"impl": "torch", "encoder": a.encoder, "batch": a.batch, "steps": a.steps,
                      "cameras": a.cameras, "size": a.size, "threads": a.threads,
                      "parameters": sum(q.numel() for net in nets for q in net.parameters()),
                      "train_step_ms": train_ms, "infer_ms": infer_ms}))


if __name__ == "__main__":
    main()
