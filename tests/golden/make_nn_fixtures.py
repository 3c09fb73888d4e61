#!/usr/bin/python3
"""Generates the golden fixtures of core/nn's tests (tests/nn/*_golden_test.cc) with PyTorch.

Run with Debian's python3-torch (torch 1.13 CPU) from the repository root:
    /usr/bin/python3 tests/golden/make_nn_fixtures.py
It writes tests/golden/nn/*.h5 (committed, so CI needs no torch). The ConditionalUnet1D below is
a faithful copy of Diffusion Policy's diffusion_policy/model/diffusion/conditional_unet1d.py
(without local conditioning, which efflow does not use), so its state_dict names are the names
efflow's C++ ConditionalUnet1D registers.

Every fixture stores inputs and results in float64 (UNet weights in float32). They are
drawn in float32 and then widened, so a float32 run and a float64 run start from the same
numbers; results are computed by PyTorch in float64 (the reference) and, for the outputs, in
float32 too (to show the size of PyTorch's own float32 error).
"""
import math
import os

import h5py
import numpy as np
import torch
import torch.nn as nn

OUT_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "nn")


# ----------------------------------------------------------------- Diffusion Policy's UNet
class SinusoidalPosEmb(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.dim = dim

    def forward(self, x):
        half_dim = self.dim // 2
        emb = math.log(10000) / (half_dim - 1)
        # Diffusion Policy computes the frequencies in the default dtype (float32); taking x's
        # dtype is the same for float32 and makes the float64 reference truly float64.
        emb = torch.exp(torch.arange(half_dim, device=x.device, dtype=x.dtype) * -emb)
        emb = x[:, None] * emb[None, :]
        emb = torch.cat((emb.sin(), emb.cos()), dim=-1)
        return emb


class Downsample1d(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.conv = nn.Conv1d(dim, dim, 3, 2, 1)

    def forward(self, x):
        return self.conv(x)


class Upsample1d(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.conv = nn.ConvTranspose1d(dim, dim, 4, 2, 1)

    def forward(self, x):
        return self.conv(x)


class Conv1dBlock(nn.Module):
    def __init__(self, inp_channels, out_channels, kernel_size, n_groups=8):
        super().__init__()
        self.block = nn.Sequential(
            nn.Conv1d(inp_channels, out_channels, kernel_size, padding=kernel_size // 2),
            nn.GroupNorm(n_groups, out_channels),
            nn.Mish(),
        )

    def forward(self, x):
        return self.block(x)


class ConditionalResidualBlock1D(nn.Module):
    def __init__(self, in_channels, out_channels, cond_dim, kernel_size=3, n_groups=8,
                 cond_predict_scale=False):
        super().__init__()
        self.blocks = nn.ModuleList([
            Conv1dBlock(in_channels, out_channels, kernel_size, n_groups=n_groups),
            Conv1dBlock(out_channels, out_channels, kernel_size, n_groups=n_groups),
        ])
        cond_channels = out_channels * 2 if cond_predict_scale else out_channels
        self.cond_predict_scale = cond_predict_scale
        self.out_channels = out_channels
        # Diffusion Policy ends this Sequential with einops' Rearrange('batch t -> batch t 1'),
        # which has no parameters; the unsqueeze in forward() is the same thing.
        self.cond_encoder = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, cond_channels))
        self.residual_conv = (nn.Conv1d(in_channels, out_channels, 1)
                              if in_channels != out_channels else nn.Identity())

    def forward(self, x, cond):
        out = self.blocks[0](x)
        embed = self.cond_encoder(cond).unsqueeze(-1)
        if self.cond_predict_scale:
            embed = embed.reshape(embed.shape[0], 2, self.out_channels, 1)
            scale = embed[:, 0, ...]
            bias = embed[:, 1, ...]
            out = scale * out + bias
        else:
            out = out + embed
        out = self.blocks[1](out)
        out = out + self.residual_conv(x)
        return out


class ConditionalUnet1D(nn.Module):
    def __init__(self, input_dim, global_cond_dim=None, diffusion_step_embed_dim=256,
                 down_dims=(256, 512, 1024), kernel_size=3, n_groups=8, cond_predict_scale=False):
        super().__init__()
        all_dims = [input_dim] + list(down_dims)
        start_dim = down_dims[0]
        dsed = diffusion_step_embed_dim
        diffusion_step_encoder = nn.Sequential(
            SinusoidalPosEmb(dsed),
            nn.Linear(dsed, dsed * 4),
            nn.Mish(),
            nn.Linear(dsed * 4, dsed),
        )
        cond_dim = dsed
        if global_cond_dim is not None:
            cond_dim += global_cond_dim
        in_out = list(zip(all_dims[:-1], all_dims[1:]))
        mid_dim = all_dims[-1]
        kw = dict(cond_dim=cond_dim, kernel_size=kernel_size, n_groups=n_groups,
                  cond_predict_scale=cond_predict_scale)
        self.mid_modules = nn.ModuleList([
            ConditionalResidualBlock1D(mid_dim, mid_dim, **kw),
            ConditionalResidualBlock1D(mid_dim, mid_dim, **kw),
        ])
        down_modules = nn.ModuleList([])
        for ind, (dim_in, dim_out) in enumerate(in_out):
            is_last = ind >= (len(in_out) - 1)
            down_modules.append(nn.ModuleList([
                ConditionalResidualBlock1D(dim_in, dim_out, **kw),
                ConditionalResidualBlock1D(dim_out, dim_out, **kw),
                Downsample1d(dim_out) if not is_last else nn.Identity(),
            ]))
        up_modules = nn.ModuleList([])
        for ind, (dim_in, dim_out) in enumerate(reversed(in_out[1:])):
            # As in Diffusion Policy: ind never reaches len(in_out) - 1, so every up level
            # upsamples (which undoes the len(in_out) - 1 downsamplings).
            is_last = ind >= (len(in_out) - 1)
            up_modules.append(nn.ModuleList([
                ConditionalResidualBlock1D(dim_out * 2, dim_in, **kw),
                ConditionalResidualBlock1D(dim_in, dim_in, **kw),
                Upsample1d(dim_in) if not is_last else nn.Identity(),
            ]))
        final_conv = nn.Sequential(
            Conv1dBlock(start_dim, start_dim, kernel_size=kernel_size),
            nn.Conv1d(start_dim, input_dim, 1),
        )
        self.diffusion_step_encoder = diffusion_step_encoder
        self.up_modules = up_modules
        self.down_modules = down_modules
        self.final_conv = final_conv

    def forward(self, sample, timestep, global_cond=None):
        sample = sample.transpose(1, 2)  # einops 'b h t -> b t h'
        timesteps = timestep.expand(sample.shape[0])
        global_feature = self.diffusion_step_encoder(timesteps)
        if global_cond is not None:
            global_feature = torch.cat([global_feature, global_cond], axis=-1)
        x = sample
        h = []
        for resnet, resnet2, downsample in self.down_modules:
            x = resnet(x, global_feature)
            x = resnet2(x, global_feature)
            h.append(x)
            x = downsample(x)
        for mid_module in self.mid_modules:
            x = mid_module(x, global_feature)
        for resnet, resnet2, upsample in self.up_modules:
            x = torch.cat((x, h.pop()), dim=1)
            x = resnet(x, global_feature)
            x = resnet2(x, global_feature)
            x = upsample(x)
        x = self.final_conv(x)
        return x.transpose(1, 2)


# ----------------------------------------------------------------- ResNet-18 + spatial softmax
class BasicBlock(nn.Module):
    """torchvision's BasicBlock with GroupNorm(channels // 16) in place of BatchNorm."""

    def __init__(self, inplanes, planes, stride=1):
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 3, stride, 1, bias=False)
        self.bn1 = nn.GroupNorm(planes // 16, planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(planes, planes, 3, 1, 1, bias=False)
        self.bn2 = nn.GroupNorm(planes // 16, planes)
        self.downsample = None
        if stride != 1 or inplanes != planes:
            self.downsample = nn.Sequential(nn.Conv2d(inplanes, planes, 1, stride, bias=False),
                                            nn.GroupNorm(planes // 16, planes))

    def forward(self, x):
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class SpatialSoftmax(nn.Module):
    """robomimic's SpatialSoftmax (num_kp keypoints, fixed temperature, no noise)."""

    def __init__(self, in_c, num_kp=32, temperature=1.0):
        super().__init__()
        self.nets = nn.Conv2d(in_c, num_kp, kernel_size=1)
        self.num_kp = num_kp
        self.temperature = temperature

    def forward(self, feature):
        feature = self.nets(feature)
        h, w = feature.shape[2], feature.shape[3]
        pos_x, pos_y = np.meshgrid(np.linspace(-1., 1., w), np.linspace(-1., 1., h))
        pos_x = torch.from_numpy(pos_x.reshape(1, h * w)).to(feature.dtype)
        pos_y = torch.from_numpy(pos_y.reshape(1, h * w)).to(feature.dtype)
        feature = feature.reshape(-1, h * w)
        attention = torch.softmax(feature / self.temperature, dim=-1)
        expected_x = torch.sum(pos_x * attention, dim=1, keepdim=True)
        expected_y = torch.sum(pos_y * attention, dim=1, keepdim=True)
        return torch.cat([expected_x, expected_y], 1).view(-1, self.num_kp * 2)


class ResNet18Encoder(nn.Module):
    """base_width 64 is torchvision's (the fixture's); benchmarks/image_encoder_peer_torch.py
    uses narrower ones."""

    def __init__(self, input_channels=3, num_kp=32, feature_dim=64, base_width=64):
        super().__init__()
        self.conv1 = nn.Conv2d(input_channels, base_width, 7, 2, 3, bias=False)
        self.bn1 = nn.GroupNorm(base_width // 16, base_width)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        inplanes = base_width
        widths = [base_width * m for m in (1, 2, 4, 8)]
        for i, planes in enumerate(widths):
            stride = 1 if i == 0 else 2
            setattr(self, f"layer{i + 1}", nn.Sequential(BasicBlock(inplanes, planes, stride),
                                                         BasicBlock(planes, planes, 1)))
            inplanes = planes
        self.spatial_softmax = SpatialSoftmax(widths[-1], num_kp)
        self.fc = nn.Linear(2 * num_kp, feature_dim)

    def forward(self, x):
        x = self.maxpool(torch.relu(self.bn1(self.conv1(x))))
        for i in range(4):
            x = getattr(self, f"layer{i + 1}")(x)
        return self.fc(self.spatial_softmax(x))


def formula_weights(model):
    """Deterministic weights from a formula that tests/nn/resnet_encoder_test.cc repeats, so the
    fixture needs no 11M weights: parameter k (state_dict order, stored in the fixture) gets
    base + amp * sin(0.7 * i + k) in float64, rounded to float32 (amp = sqrt(3 / fan_in) for
    weights; GroupNorm weights 1 + 0.1 sin, other vectors 0.1 sin)."""
    index = {}
    for k, (name, p) in enumerate(model.named_parameters()):
        i = np.arange(p.numel(), dtype=np.float64)
        if p.dim() >= 2:
            fan_in = p.shape[1] * int(np.prod(p.shape[2:]))
            values = np.sqrt(3.0 / fan_in) * np.sin(0.7 * i + k)
        elif ".bn" in "." + name or "downsample.1" in name:
            values = (1.0 if name.endswith("weight") else 0.0) + 0.1 * np.sin(0.7 * i + k)
        else:
            values = 0.1 * np.sin(0.7 * i + k)
        with torch.no_grad():
            p.copy_(torch.from_numpy(values.astype(np.float32).reshape(p.shape)))
        index[name] = k
    return index


def resnet_fixture():
    """ResNet18Encoder forward and gradients on one 48x48 image (2x2 at the spatial softmax)."""
    torch.manual_seed(7)
    model = ResNet18Encoder()
    index = formula_weights(model)
    image = torch.rand(1, 3, 48, 48)
    projection = torch.randn(1, 64)
    m = model.double()
    x = image.double().requires_grad_(True)
    out = m(x)
    loss = (out * projection.double()).sum()
    loss.backward()
    path = os.path.join(OUT_DIR, "resnet18_encoder.h5")
    with h5py.File(path, "w") as f:
        f.attrs["num_parameters"] = sum(p.numel() for p in m.parameters())
        for name, k in index.items():
            f[f"param_index/{name}"] = float(k)
        f["image"] = f64(image)
        f["projection"] = f64(projection)
        f["output"] = f64(out)
        f["grad_image"] = f64(x.grad)
        # Every parameter's gradient as (sum, sum of squares), full gradients of small ones.
        for name, p in m.named_parameters():
            g = p.grad.detach()
            f[f"grad_moments/{name}"] = np.array([g.sum().item(), (g * g).sum().item()])
            if p.numel() <= 10000:
                f[f"grads/{name}"] = f64(g)
    print(f"{path}: {sum(p.numel() for p in m.parameters())} parameters")


def make_unet(input_dim, global_cond_dim, dsed, down_dims, kernel_size, n_groups):
    return ConditionalUnet1D(input_dim=input_dim, global_cond_dim=global_cond_dim,
                             diffusion_step_embed_dim=dsed, down_dims=down_dims,
                             kernel_size=kernel_size, n_groups=n_groups, cond_predict_scale=True)


def f64(t):
    return t.detach().to(torch.float64).numpy()


def write_attrs(group, **attrs):
    for k, v in attrs.items():
        group.attrs[k] = v


# ----------------------------------------------------------------- fixtures
def unet_fixture():
    """A small ConditionalUnet1D: forward output and gradients of an MSE loss."""
    torch.manual_seed(1234)
    config = dict(input_dim=4, global_cond_dim=6, dsed=16, down_dims=[16, 32], kernel_size=5,
                  n_groups=8)
    model = make_unet(**config)
    batch, horizon = 3, 8
    sample = torch.randn(batch, horizon, config["input_dim"])
    timestep = torch.tensor([0.5, 31.0, 99.0])
    global_cond = torch.randn(batch, config["global_cond_dim"])
    target = torch.randn(batch, horizon, config["input_dim"])

    results = {}
    for dtype in (torch.float32, torch.float64):
        m = make_unet(**config).to(dtype)
        m.load_state_dict({k: v.to(dtype) for k, v in model.state_dict().items()})
        x = sample.detach().clone().to(dtype).requires_grad_(True)
        c = global_cond.detach().clone().to(dtype).requires_grad_(True)
        out = m(x, timestep.to(dtype), c)
        loss = torch.nn.functional.mse_loss(out, target.to(dtype))
        loss.backward()
        results[dtype] = (m, x, c, out, loss)

    m64, x64, c64, out64, loss64 = results[torch.float64]
    out32 = results[torch.float32][3]
    path = os.path.join(OUT_DIR, "unet1d_small.h5")
    with h5py.File(path, "w") as f:
        write_attrs(f, **{k: (np.array(v) if isinstance(v, list) else v)
                          for k, v in config.items()})
        write_attrs(f, batch=batch, horizon=horizon,
                    num_parameters=sum(p.numel() for p in model.parameters()))
        # float32 holds the weights exactly (they were drawn in float32) at half the size.
        params = f.create_group("params")
        for name, p in model.state_dict().items():
            params[name] = p.detach().numpy()
        f["sample"] = f64(sample)
        f["timestep"] = f64(timestep)
        f["global_cond"] = f64(global_cond)
        f["target"] = f64(target)
        f["output"] = f64(out64)
        f["output_float32"] = f64(out32)
        f["loss"] = f64(loss64)
        f["grad_sample"] = f64(x64.grad)
        f["grad_global_cond"] = f64(c64.grad)
        grads = f.create_group("grads")
        for name, p in m64.named_parameters():
            grads[name] = f64(p.grad)
    err = (out32.double() - out64).abs().max().item() / out64.abs().max().item()
    print(f"{path}: {sum(p.numel() for p in model.parameters())} parameters, "
          f"torch float32 vs float64 output rel. error {err:.2e}")


def adamw_fixture():
    """Three AdamW steps on a small Linear with given gradients, then a cosine-warmup LR."""
    torch.manual_seed(99)
    lin = nn.Linear(5, 3)
    w0 = {k: v.clone() for k, v in lin.state_dict().items()}
    lin64 = nn.Linear(5, 3).double()
    lin64.load_state_dict({k: v.double() for k, v in w0.items()})
    options = dict(lr=1e-2, betas=(0.95, 0.999), eps=1e-8, weight_decay=0.1)
    opt = torch.optim.AdamW(lin64.parameters(), **options)
    steps = 3
    grads = [{n: torch.randn_like(p) for n, p in lin.named_parameters()} for _ in range(steps)]
    path = os.path.join(OUT_DIR, "adamw.h5")
    with h5py.File(path, "w") as f:
        write_attrs(f, lr=options["lr"], beta1=options["betas"][0], beta2=options["betas"][1],
                    eps=options["eps"], weight_decay=options["weight_decay"], steps=steps)
        g0 = f.create_group("initial")
        for name, value in w0.items():
            g0[name] = f64(value)
        for s in range(steps):
            for name, p in lin64.named_parameters():
                p.grad = grads[s][name].double()
            opt.step()
            gs = f.create_group(f"step{s + 1}")
            gg = gs.create_group("grads")
            gp = gs.create_group("params")
            for name, p in lin64.named_parameters():
                gg[name] = f64(grads[s][name])
                gp[name] = f64(p)
        state = f.create_group("final_state")
        for name, p in lin64.named_parameters():
            st = opt.state[p]
            state[f"exp_avg/{name}"] = f64(st["exp_avg"])
            state[f"exp_avg_sq/{name}"] = f64(st["exp_avg_sq"])
            state[f"step/{name}"] = float(st["step"])
    print(f"{path}: {steps} AdamW steps")


def count_reference_unet():
    model = make_unet(input_dim=10, global_cond_dim=128, dsed=64, down_dims=[64, 128, 256],
                      kernel_size=5, n_groups=8)
    n = sum(p.numel() for p in model.parameters())
    print(f"ConditionalUnet1D [64,128,256], k5, g8, d64, a10, c128: {n} parameters")
    return n


if __name__ == "__main__":
    os.makedirs(OUT_DIR, exist_ok=True)
    torch.set_num_threads(1)
    assert count_reference_unet() == 4550538
    unet_fixture()
    adamw_fixture()
    resnet_fixture()
