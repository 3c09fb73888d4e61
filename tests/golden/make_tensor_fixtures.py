#!/usr/bin/python3
"""Generates the golden fixture of core/tensor's ops test (tests/tensor/ops_golden_test.cc).

Run with Debian's python3-torch (torch 1.13 CPU) and h5py from the repository root:
    /usr/bin/python3 tests/golden/make_tensor_fixtures.py
It writes tests/golden/tensor/ops.h5 (committed, so CI needs no torch). Layout:
    /<op>/<case>/in0, in1, ...   inputs (x, weight, bias, ...), absent when undefined
    /<op>/<case>/out             forward result
    /<op>/<case>/gout            a random upstream gradient
    /<op>/<case>/gin0, ...       gradients of sum(out * gout) w.r.t. each input
    /<op>/<case> attributes      the op's options (int64 scalars)
Inputs are drawn in float32 and stored widened to float64, so a float32 and a float64 run start
from the same numbers; results are PyTorch's in float64 (the reference for both).
"""
import os

import h5py
import numpy as np
import torch
import torch.nn.functional as F

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "tensor", "ops.h5")
rng = np.random.default_rng(20240613)


def draw(*shape, scale=1.0, low=None):
    if low is not None:  # uniform in [low, scale)
        v = rng.uniform(low, scale, size=shape)
    else:
        v = rng.standard_normal(size=shape) * scale
    return torch.tensor(v.astype(np.float32).astype(np.float64), requires_grad=True)


def write_case(h5, op, name, fn, inputs, **attrs):
    """Runs fn(*inputs) in float64, backpropagates a random gout and stores everything."""
    out = fn(*inputs)
    gout = torch.tensor(rng.standard_normal(size=out.shape).astype(np.float32).astype(np.float64))
    grads = torch.autograd.grad(out, [t for t in inputs if t is not None], gout,
                                allow_unused=True)
    grp = h5.create_group(f"{op}/{name}")
    it = iter(grads)
    for i, t in enumerate(inputs):
        if t is None:
            continue
        grp.create_dataset(f"in{i}", data=t.detach().numpy())
        g = next(it)
        grp.create_dataset(f"gin{i}", data=(torch.zeros_like(t) if g is None else g).numpy())
    grp.create_dataset("out", data=out.detach().numpy())
    grp.create_dataset("gout", data=gout.numpy())
    for k, v in attrs.items():
        grp.attrs[k] = np.int64(v)


def main():
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with h5py.File(OUT, "w") as h5:
        # ---------------------------------------------------------------- conv1d
        for name, (b, cin, t, cout, k, s, p, d, g, bias) in {
            "basic": (2, 4, 9, 6, 3, 1, 0, 1, 1, True),
            "stride2_pad1": (2, 4, 9, 6, 3, 2, 1, 1, 1, True),
            "dilation2_pad2": (2, 4, 10, 5, 3, 1, 2, 2, 1, True),
            "groups2_k5": (2, 4, 8, 6, 5, 1, 2, 1, 2, True),
            "groups4_stride3_nobias": (3, 8, 11, 4, 3, 3, 1, 2, 4, False),
            "unet_k5": (3, 8, 16, 16, 5, 1, 2, 1, 1, True),
            "pointwise": (2, 6, 5, 3, 1, 1, 0, 1, 1, True),
        }.items():
            x = draw(b, cin, t)
            w = draw(cout, cin // g, k, scale=0.3)
            bb = draw(cout) if bias else None
            write_case(h5, "conv1d", name,
                       lambda x, w, bb, s=s, p=p, d=d, g=g: F.conv1d(x, w, bb, s, p, d, g),
                       [x, w, bb], stride=s, padding=p, dilation=d, groups=g)
        # ---------------------------------------------------------------- conv_transpose1d
        for name, (b, cin, t, cout, k, s, p, op, d, g, bias) in {
            "unet_k4_s2": (2, 6, 8, 6, 4, 2, 1, 0, 1, 1, True),
            "stride3_outpad2": (2, 4, 5, 3, 3, 3, 1, 2, 1, 1, True),
            "groups2_dilation2": (2, 4, 6, 6, 3, 1, 1, 0, 2, 2, True),
            "dilation3_outpad1_nobias": (2, 3, 5, 2, 2, 1, 0, 1, 3, 1, False),
            "groups3_stride2": (2, 6, 4, 9, 3, 2, 0, 1, 1, 3, True),
        }.items():
            x = draw(b, cin, t)
            w = draw(cin, cout // g, k, scale=0.3)
            bb = draw(cout) if bias else None
            write_case(h5, "conv_transpose1d", name,
                       lambda x, w, bb, s=s, p=p, op=op, d=d, g=g:
                       F.conv_transpose1d(x, w, bb, s, p, op, g, d),
                       [x, w, bb], stride=s, padding=p, output_padding=op, dilation=d, groups=g)
        # ---------------------------------------------------------------- conv2d
        for name, (b, cin, h, wd, cout, kh, kw, s, p, g, bias) in {
            "basic_pad1": (2, 3, 7, 6, 4, 3, 3, (1, 1), (1, 1), 1, True),
            "stride21_pad10": (2, 3, 9, 8, 5, 3, 2, (2, 1), (1, 0), 1, True),
            "groups2_stride2": (2, 4, 6, 6, 6, 3, 3, (2, 2), (1, 1), 2, True),
            "resnet_stem_nobias": (1, 3, 12, 12, 4, 7, 7, (2, 2), (3, 3), 1, False),
        }.items():
            x = draw(b, cin, h, wd)
            w = draw(cout, cin // g, kh, kw, scale=0.3)
            bb = draw(cout) if bias else None
            write_case(h5, "conv2d", name,
                       lambda x, w, bb, s=s, p=p, g=g: F.conv2d(x, w, bb, s, p, 1, g),
                       [x, w, bb], stride_h=s[0], stride_w=s[1], padding_h=p[0],
                       padding_w=p[1], groups=g)
        # ---------------------------------------------------------------- group_norm
        for name, (shape, groups, affine) in {
            "unet_b3_c8_t5": ((3, 8, 5), 4, True),
            "image_4d": ((2, 6, 3, 4), 3, True),
            "one_group_no_affine": ((2, 4, 7), 1, False),
            "channels_as_groups": ((2, 4, 3), 4, True),
        }.items():
            x = draw(*shape, scale=2.0)
            x.data += 0.5
            c = shape[1]
            w = draw(c) if affine else None
            bb = draw(c) if affine else None
            write_case(h5, "group_norm", name,
                       lambda x, w, bb, groups=groups: F.group_norm(x, groups, w, bb, 1e-5),
                       [x, w, bb], groups=groups)
        # ---------------------------------------------------------------- layer_norm
        for name, (shape, nd, affine) in {
            "last_dim": ((3, 5, 6), 1, True),
            "last_two_dims": ((3, 5, 6), 2, True),
            "no_affine": ((4, 7), 1, False),
        }.items():
            x = draw(*shape, scale=1.5)
            norm_shape = shape[len(shape) - nd:]
            w = draw(*norm_shape) if affine else None
            bb = draw(*norm_shape) if affine else None
            write_case(h5, "layer_norm", name,
                       lambda x, w, bb, ns=norm_shape: F.layer_norm(x, ns, w, bb, 1e-5),
                       [x, w, bb], normalized_dims=nd)
        # ---------------------------------------------------------------- mish
        x = torch.tensor(np.linspace(-9, 9, 61).astype(np.float32).astype(np.float64),
                         requires_grad=True)
        write_case(h5, "mish", "range", F.mish, [x])
        write_case(h5, "mish", "random", F.mish, [draw(4, 13, scale=3.0)])
        # ---------------------------------------------------------------- pools
        for name, (shape, k, s, p) in {
            "k3_s2_p1": ((2, 3, 7, 8), (3, 3), (2, 2), (1, 1)),
            "k2_s2": ((2, 2, 6, 5), (2, 2), (2, 2), (0, 0)),
            "k32_s12_p10": ((1, 3, 7, 7), (3, 2), (1, 2), (1, 0)),
        }.items():
            attrs = dict(kernel_h=k[0], kernel_w=k[1], stride_h=s[0], stride_w=s[1],
                         padding_h=p[0], padding_w=p[1])
            write_case(h5, "max_pool2d", name,
                       lambda x, k=k, s=s, p=p: F.max_pool2d(x, k, s, p), [draw(*shape)], **attrs)
            write_case(h5, "avg_pool2d", name,
                       lambda x, k=k, s=s, p=p: F.avg_pool2d(x, k, s, p, count_include_pad=True),
                       [draw(*shape)], **attrs)
        for name, (shape, out) in {
            "7x9_to_3x4": ((2, 3, 7, 9), (3, 4)),
            "to_1x1": ((2, 4, 5, 6), (1, 1)),
            "upsample_3x3_to_5x4": ((1, 2, 3, 3), (5, 4)),
        }.items():
            write_case(h5, "adaptive_avg_pool2d", name,
                       lambda x, out=out: F.adaptive_avg_pool2d(x, out), [draw(*shape)],
                       out_h=out[0], out_w=out[1])
        # ---------------------------------------------------------------- mse, embedding
        write_case(h5, "mse_loss", "basic", F.mse_loss, [draw(4, 5), draw(4, 5)])
        t = torch.tensor(np.array([0.0, 1.0, 17.0, 99.0, 3.5]), requires_grad=True)

        def sinusoidal(t, dim=16):
            half = dim // 2
            emb = np.log(10000) / (half - 1)
            emb = torch.exp(torch.arange(half, dtype=t.dtype) * -emb)
            emb = t[:, None] * emb[None, :]
            return torch.cat((emb.sin(), emb.cos()), dim=-1)

        write_case(h5, "sinusoidal_embedding", "dim16", sinusoidal, [t], dim=16)
    print(f"wrote {OUT} ({os.path.getsize(OUT)} bytes)")


if __name__ == "__main__":
    main()
