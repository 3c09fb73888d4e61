#!/usr/bin/python3
"""PyTorch peer of benchmarks/unet1d_bench: the identical ConditionalUnet1D (Diffusion Policy's
class, shared with the golden-fixture script tests/golden/make_nn_fixtures.py), the same flags,
the same measurements and JSON keys.

Run with Debian's python3-torch:  /usr/bin/python3 benchmarks/unet1d_peer_torch.py --threads 2
"""
import argparse
import json
import os
import statistics
import sys
import time

import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "golden"))
from make_nn_fixtures import ConditionalUnet1D  # noqa: E402


def timings_ms(warmup, repeats, fn):
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1e3)
    return times


def median_ms(warmup, repeats, fn):
    return statistics.median(timings_ms(warmup, repeats, fn))


def percentile(times, q):
    ordered = sorted(times)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--dims", default="64,128,256")
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--horizon", type=int, default=16)
    p.add_argument("--action-dim", type=int, default=10)
    p.add_argument("--cond-dim", type=int, default=128)
    p.add_argument("--embed-dim", type=int, default=64)
    p.add_argument("--infer-batch", type=int, default=5)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--warmup", type=int, default=3)
    p.add_argument("--repeats", type=int, default=15)
    p.add_argument("--infer-only", action="store_true",
                   help="skip the train step; time --infer-repeats forward passes (p50, p99)")
    p.add_argument("--infer-repeats", type=int, default=60)
    a = p.parse_args()

    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    dims = [int(d) for d in a.dims.split(",")]
    net = ConditionalUnet1D(input_dim=a.action_dim, global_cond_dim=a.cond_dim,
                            diffusion_step_embed_dim=a.embed_dim, down_dims=dims,
                            kernel_size=5, n_groups=8, cond_predict_scale=True)
    opt = torch.optim.AdamW(net.parameters(), lr=1e-4, betas=(0.95, 0.999), weight_decay=1e-6)
    x = torch.randn(a.batch, a.horizon, a.action_dim)
    t = torch.rand(a.batch)
    cond = torch.randn(a.batch, a.cond_dim)
    target = torch.randn(a.batch, a.horizon, a.action_dim)

    def train_step():
        opt.zero_grad(set_to_none=True)
        loss = torch.nn.functional.mse_loss(net(x, t, global_cond=cond), target)
        loss.backward()
        opt.step()

    train_ms = None if a.infer_only else median_ms(a.warmup, a.repeats, train_step)
    net.eval()
    xi = torch.randn(a.infer_batch, a.horizon, a.action_dim)
    ti = torch.rand(a.infer_batch)
    ci = torch.randn(a.infer_batch, a.cond_dim)

    def infer():
        with torch.no_grad():
            net(xi, ti, global_cond=ci)

    infer_times = timings_ms(a.warmup * 3, a.infer_repeats, infer)
    print(json.dumps({"impl": "torch " + torch.__version__,
                      "params": sum(p.numel() for p in net.parameters()),
                      "train_step_ms": train_ms, "infer_ms": statistics.median(infer_times),
                      "infer_p99_ms": percentile(infer_times, 0.99), "threads": a.threads,
                      "dims": dims, "batch": a.batch, "infer_batch": a.infer_batch}))


if __name__ == "__main__":
    main()
