#!/usr/bin/python3
"""StableIDM in PyTorch eager: the Python peer of libidm's C++ model (bench/peers/README.md).

The same network as libidm/models/{stableidm.cpp,dfa.h,encoders.cpp} for the stableidm family with
the small_cnn encoder and the "line" DFA extractor (the cpu and tiny presets), with the C++
parameter names, so it loads a run directory's checkpoints/step-N/weights.pt (a libtorch archive,
read with torch.jit.load) with load_state_dict(strict=True).

  stableidm_peer.py --run DIR --compare [--negative-control]   # outputs equal to 1e-4?
  stableidm_peer.py --run DIR --time --threads 2 [--reps 10] [--stream-reps 50]
  stableidm_peer.py --run DIR --flops     # FLOPs of one train step and one stream push
  stableidm_peer.py --sgemm 2048 --threads 2

Written for Debian's python3-torch (1.13); run it with /usr/bin/python3.
"""

import argparse
import collections
import json
import math
import os
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
TOLERANCE = 1e-4


def read_archive(path):
    """name -> tensor of a libtorch OutputArchive (torch::serialize, e.g. weights.pt)."""
    module = torch.jit.load(path, map_location="cpu")
    tensors = {}
    for name, value in module.named_parameters():
        tensors[name] = value.detach()
    for name, value in module.named_buffers():
        tensors[name] = value.detach()
    return tensors


def read_json(path):
    with open(path) as f:
        return json.load(f)


# ---- Model (mirrors libidm/models) -------------------------------------------------------------


class SmallCnnEncoder(nn.Module):
    """encoders.cpp SmallCnnEncoderImpl: stride-2 stem, then `stages` of two 3x3 convs."""

    def __init__(self, enc):
        super().__init__()
        layers = []

        def conv_gn_gelu(cin, cout, stride):
            layers.append(nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False))
            layers.append(nn.GroupNorm(math.gcd(8, cout), cout))
            layers.append(nn.GELU())

        c, channels = enc["width"], enc["channels"]
        conv_gn_gelu(3, c, 2)
        for s in range(enc["stages"]):
            out = channels if s + 1 == enc["stages"] else min(c * 2, channels)
            conv_gn_gelu(c, out, 2)
            conv_gn_gelu(out, out, 1)
            c = out
        self.net = nn.Sequential(*layers)
        self.channels = channels

    def forward(self, images):
        grid = self.net(images)
        return grid, grid.mean((2, 3))


def line_splat(k, angle_deg):
    """dfa.h LineExtractorImpl: bilinear splat of k taps along the line at angle_deg [k, k*k]."""
    th = angle_deg * math.pi / 180.0
    centre = (k - 1) / 2.0
    splat = torch.zeros(k, k * k)
    for j in range(k):
        s = (j - (k - 1) / 2.0) / max(abs(math.cos(th)), abs(math.sin(th)))
        px, py = centre + s * math.cos(th), centre - s * math.sin(th)
        x0, y0 = math.floor(px), math.floor(py)
        fx, fy = px - x0, py - y0
        for dy in (0, 1):
            for dx in (0, 1):
                xx, yy = x0 + dx, y0 + dy
                wgt = (fx if dx else 1 - fx) * (fy if dy else 1 - fy)
                if 0 <= xx < k and 0 <= yy < k and wgt > 0:
                    splat[j, yy * k + xx] += float(wgt)
    return splat


class LineExtractor(nn.Module):
    """D_theta "line": line conv (taps x splat), 1x1 conv, GELU.

    line_conv "shifted" is the C++ algorithm (one shifted multiply-add per touched kernel cell);
    "depthwise" is the textbook conv2d(groups=C) it equals.
    """

    line_conv_mode = "shifted"

    def __init__(self, channels, k, angle_deg):
        super().__init__()
        self.k, self.channels = k, channels
        self.taps = nn.Parameter(torch.randn(channels, k) / math.sqrt(k))
        self.register_buffer("splat", line_splat(k, angle_deg))
        self.built_splat = self.splat.clone()  # to check the loaded buffer against
        self.pointwise = nn.Conv2d(channels, channels, 1)
        self.refresh_cells()

    def refresh_cells(self):
        col = self.splat.abs().sum(0)
        self.cells = [c for c in range(self.k * self.k) if col[c].item() > 0]

    def line_conv(self, grid):
        k, p = self.k, self.k // 2
        kernel = self.taps.mm(self.splat)  # [C, k*k]
        if self.line_conv_mode == "depthwise":
            return F.conv2d(grid, kernel.view(self.channels, 1, k, k), padding=p,
                            groups=self.channels)
        h, w = grid.shape[2], grid.shape[3]
        padded = F.pad(grid, (p, p, p, p))
        y = None
        for cell in self.cells:
            yy, xx = divmod(cell, k)
            term = padded[:, :, yy:yy + h, xx:xx + w] * kernel[:, cell].view(1, self.channels, 1, 1)
            y = term if y is None else y + term
        return y if y is not None else torch.zeros_like(grid)

    def forward(self, grid, mask):
        return F.gelu(self.pointwise(self.line_conv(grid)))


def masked_average_pool(x, mask):
    return (x * mask).sum((2, 3)) / mask.sum((2, 3)).clamp_min(1.0)


def region_masked_pool(x, mask, s):
    """dfa.pool_grid = s > 1: masked mean per region of an s x s partition, then the coverages."""
    n, h, w = x.shape[0], x.shape[2], x.shape[3]
    num = F.adaptive_avg_pool2d(x * mask, (s, s))
    coverage = F.adaptive_avg_pool2d(mask, (s, s))
    cells = max(1.0, h * w / (s * s))
    pooled = num / coverage.clamp_min(1.0 / cells)
    return torch.cat([pooled.reshape(n, -1), coverage.reshape(n, -1)], 1)


def pool(x, mask, s):
    return region_masked_pool(x, mask, s) if s > 1 else masked_average_pool(x, mask)


def pool_width(channels, s):
    return (channels + 1) * s * s if s > 1 else channels


class Dfa(nn.Module):
    def __init__(self, channels, global_channels, dfa):
        super().__init__()
        if dfa["extractor"] != "line":
            raise ValueError(f"dfa.extractor: the peer implements 'line', got {dfa['extractor']!r}")
        self.angles, self.tau = dfa["angles"], dfa["tau"]
        self.pool_grid = dfa.get("pool_grid", 1)
        for k in range(self.angles):
            self.add_module(f"extractor{k}",
                            LineExtractor(channels, dfa["kernel_size"], 180.0 * k / self.angles))
            self.add_module(f"projection{k}", nn.Linear(pool_width(channels, self.pool_grid),
                                                        dfa["channels_per_direction"]))
        self.context = nn.Linear(global_channels, self.angles)

    def forward(self, grid, global_, mask):
        weights = torch.softmax(self.context(global_) / self.tau, 1)
        masked = grid * mask
        parts = []
        for k in range(self.angles):
            d = getattr(self, f"extractor{k}")(masked, mask)
            p = getattr(self, f"projection{k}")(pool(d, mask, self.pool_grid))
            parts.append(weights[:, k:k + 1] * p)
        return torch.cat(parts, 1), weights


class NonNegativeScalar(nn.Module):
    def __init__(self, init, learnable):
        super().__init__()
        self.learnable = learnable
        if learnable:
            rho = init if init > 20 else math.log(math.expm1(init))
            self.rho = nn.Parameter(torch.full((), rho))
        else:
            self.register_buffer("beta", torch.full((), max(init, 0.0)))

    def forward(self):
        return F.softplus(self.rho) if self.learnable else self.beta.clamp_min(0.0)


def flat(t):
    return t.reshape((t.shape[0] * t.shape[1],) + tuple(t.shape[2:]))


def unflat(t, b, k):
    return t.reshape((b, k) + tuple(t.shape[1:]))


def base_grid(h, w):
    ys = (torch.arange(h, dtype=torch.float32) + 0.5) * (2.0 / h) - 1.0
    xs = (torch.arange(w, dtype=torch.float32) + 0.5) * (2.0 / w) - 1.0
    my, mx = torch.meshgrid(ys, xs, indexing="ij")
    return torch.stack([mx, my], -1).unsqueeze(0)


class TemporalFusion(nn.Module):
    def __init__(self, channels, fusion):
        super().__init__()
        h = fusion["hidden"]
        self.max_offset = fusion["max_offset"]
        self.reduce = nn.Conv2d(channels, h, 1)
        self.conv1 = nn.Conv2d(2 * h + 2, h, 3, padding=1)
        self.conv2 = nn.Conv2d(h, 3, 3, padding=1)
        self.beta = NonNegativeScalar(fusion["beta_init"], fusion["beta_learnable"])

    def forward(self, grid, mask):
        b, k, _, h, w = grid.shape
        if k < 2:
            return grid, mask
        fused, fused_mask = self.fuse_pairs(flat(grid[:, 1:]), flat(grid[:, :k - 1]),
                                            flat(mask[:, 1:]), flat(mask[:, :k - 1]))
        grid = torch.cat([grid[:, 0:1], unflat(fused, b, k - 1)], 1)
        mask = torch.cat([mask[:, 0:1], unflat(fused_mask, b, k - 1)], 1)
        return grid, mask

    def fuse_pairs(self, cur, prev, mcur, mprev):
        """N independent pairs (G_tau = cur, G_tau-1 = prev) [N,...] -> fused grid, fused mask."""
        h, w = cur.shape[2], cur.shape[3]
        feat = torch.cat([self.reduce(cur), self.reduce(prev), mcur, mprev], 1)
        head = self.conv2(F.gelu(self.conv1(feat)))
        offsets = self.max_offset * torch.tanh(head[:, 0:2])
        gate = torch.sigmoid(head[:, 2:3])
        scale = torch.tensor([2.0 / w, 2.0 / h]).view(1, 1, 1, 2)
        sample = base_grid(h, w) + offsets.permute(0, 2, 3, 1) * scale
        opt = dict(mode="bilinear", padding_mode="zeros", align_corners=False)
        warped = F.grid_sample(prev, sample, **opt)
        warped_mask = F.grid_sample(mprev, sample, **opt)
        beta = self.beta()
        fused = cur + beta * gate * (warped - cur)
        fused_mask = (mcur + beta * gate * (warped_mask - mcur)).clamp(0.0, 1.0)
        return fused, fused_mask


class CausalTcn(nn.Module):
    def __init__(self, cin, cout, tcn):
        super().__init__()
        self.kernel_size, self.dilations = tcn["kernel_size"], tcn["dilations"]
        self.input = nn.Linear(cin, tcn["hidden"])
        for i in range(len(self.dilations)):
            for j in range(self.kernel_size):
                self.add_module(f"block{i}_tap{j}",
                                nn.Linear(tcn["hidden"], tcn["hidden"], bias=(j == 0)))
        self.output = nn.Linear(tcn["hidden"], cout)

    def forward(self, z):
        x = self.input(z)
        length, k = x.shape[1], self.kernel_size
        for i, d in enumerate(self.dilations):
            y = None
            for j in range(k):
                shift = (k - 1 - j) * d
                if shift >= length and j != 0:
                    continue
                xs = x
                if shift >= length:
                    xs = torch.zeros_like(x)
                elif shift > 0:
                    xs = torch.cat([x.new_zeros(x.shape[0], shift, x.shape[2]),
                                    x[:, :length - shift]], 1)
                term = getattr(self, f"block{i}_tap{j}")(xs)
                y = term if y is None else y + term
            x = x + F.gelu(y)
        return self.output(x)


class StableIdm(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        if not cfg["model"].startswith("stableidm"):
            raise ValueError(f"model: the peer implements the stableidm family, got {cfg['model']!r}")
        if cfg["encoder"]["type"] != "small_cnn":
            raise ValueError(f"encoder.type: the peer implements small_cnn, "
                             f"got {cfg['encoder']['type']!r}")
        self.cfg = cfg
        self.encoder = SmallCnnEncoder(cfg["encoder"])
        c = cg = self.encoder.channels
        dfa = cfg["dfa"]
        descriptor = dfa["angles"] * dfa["channels_per_direction"]
        self.fusion = TemporalFusion(c, cfg["fusion"]) if cfg["use_fusion"] else None
        if cfg["use_dfa"]:
            self.dfa = Dfa(c, cg, dfa)
        else:
            self.dfa = None
            self.isotropic = nn.Linear(pool_width(c, dfa.get("pool_grid", 1)), descriptor)
        self.regressor = nn.Sequential(nn.Linear(descriptor, cfg["head_hidden"]), nn.GELU(),
                                       nn.Linear(cfg["head_hidden"], cfg["action_dim"]))
        if cfg["use_tcn"]:
            self.tcn = CausalTcn(descriptor, cfg["action_dim"], cfg["tcn"])
            self.beta_tcn = NonNegativeScalar(cfg["tcn"]["beta_init"], cfg["tcn"]["beta_learnable"])
        else:
            self.tcn = None

    def encode_frame(self, images, masks):
        """[N,3,H,W], [N,1,H,W] -> (grid [N,C,h,w], global [N,Cg], mask [N,1,h,w])."""
        use_mask = self.cfg["use_mask"]
        grid, global_ = self.encoder(images * masks if use_mask else images)
        h, w = grid.shape[2], grid.shape[3]
        if use_mask:
            mask = F.adaptive_avg_pool2d(masks, (h, w))
        else:
            mask = torch.ones(grid.shape[0], 1, h, w)
        return grid, global_, mask

    def head(self, grid, global_, mask):
        """A window [B,K,...] -> (actions [B,K,D], dfa weights [B,K,A] or None)."""
        b, k = grid.shape[0], grid.shape[1]
        if self.fusion is not None:
            grid, mask = self.fusion(grid, mask)
        z, weights = self.describe(flat(grid), flat(global_), flat(mask))
        return self.regress(unflat(z, b, k), None if weights is None else unflat(weights, b, k))

    def describe(self, grid, global_, mask):
        """z_t [N,A*P] and DFA weights [N,A] (or None) of N (fused) grids."""
        if self.dfa is not None:
            return self.dfa(grid, global_, mask)
        return self.isotropic(pool(grid, mask, self.cfg["dfa"].get("pool_grid", 1))), None

    def regress(self, z, weights):
        """h + beta_TCN f_TCN over a window of descriptors [B,K,A*P] -> (actions, weights)."""
        actions = self.regressor(z)
        if self.tcn is not None:
            actions = actions + self.beta_tcn() * self.tcn(z)
        return actions, weights

    def describe_step(self, prev, cur):
        """Streaming: (z at window position 0, z at positions >= 1, weights) of frame `cur`."""
        grid, global_, mask = cur
        if self.fusion is None:
            z, w = self.describe(grid, global_, mask)
            return z, z, w
        n = grid.shape[0]
        fused, fused_mask = self.fusion.fuse_pairs(grid, prev[0], mask, prev[2])
        z, w = self.describe(torch.cat([grid, fused]), torch.cat([global_, global_]),
                             torch.cat([mask, fused_mask]))
        return z[:n], z[n:], (None if w is None else w[:n])

    def forward(self, images, masks):
        b, k = images.shape[0], images.shape[1]
        grid, global_, mask = self.encode_frame(flat(images), flat(masks))
        return self.head(unflat(grid, b, k), unflat(global_, b, k), unflat(mask, b, k))


def load_run(run_dir):
    """(model with the latest checkpoint's weights, normalizer mean, std) of a run directory."""
    cfg = read_json(os.path.join(run_dir, "model.json"))
    model = StableIdm(cfg)
    pointer = read_json(os.path.join(run_dir, "checkpoint.json"))
    state = read_archive(os.path.join(run_dir, pointer["dir"], "weights.pt"))
    model.load_state_dict(state, strict=True)
    for m in model.modules():
        if isinstance(m, LineExtractor):
            m.refresh_cells()
    norm = read_json(os.path.join(run_dir, "normalizer.json"))
    return model, torch.tensor(norm["mean"]), torch.tensor(norm["std"])


# ---- Streaming (mirrors libidm/infer/predictor.cpp StreamingIdm) -------------------------------


def images_from_bytes(rgb):
    """[N,H,W,3] uint8 -> normalised [N,3,H,W] (ImagesFromBytes)."""
    x = rgb.permute(0, 3, 1, 2).to(torch.float32).div(255.0)
    mean = torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1)
    std = torch.tensor(IMAGENET_STD).view(1, 3, 1, 1)
    return ((x - mean) / std).contiguous()


class StreamingIdm:
    """mode "cached" (what StreamingIdm does now): per push the encoder, one fusion pair and the
    descriptors of one frame, then the temporal regressor over the ring of K descriptors.
    "naive" (its earlier form): a ring of K frame features and the whole Head on it."""

    mode = "cached"

    def __init__(self, model, mean, std):
        self.model, self.mean, self.std = model, mean, std
        self.window = model.cfg["window"]
        self.ring = collections.deque()
        self.last = None

    @torch.no_grad()
    def push(self, rgb, mask):
        """rgb [H,W,3] uint8, mask [H,W] uint8 0/1 -> (action [D] control units, weights [A])."""
        h, w = mask.shape
        f = self.model.encode_frame(images_from_bytes(rgb.unsqueeze(0)),
                                    mask.view(1, 1, h, w).to(torch.float32))
        if self.mode == "cached":
            # The first frame is its own predecessor and fills the window (offline windows
            # repeat frame 0).
            step = self.model.describe_step(self.last if self.last is not None else f, f)
            self.last = f
            f = step
        if not self.ring:
            self.ring.extend([f] * self.window)
        else:
            self.ring.popleft()
            self.ring.append(f)
        if self.mode == "cached":
            z = torch.stack([self.ring[0][0]] + [s[1] for s in list(self.ring)[1:]], 1)
            w = None if self.ring[0][2] is None else torch.stack([s[2] for s in self.ring], 1)
            actions, weights = self.model.regress(z, w)
        else:
            grid, global_, m = (torch.stack([fr[i] for fr in self.ring], 1) for i in range(3))
            actions, weights = self.model.head(grid, global_, m)
        a = actions[0, -1] * self.std + self.mean
        for g in (7, 15):
            if g < a.shape[0]:
                a[g] = a[g].clamp(0.0, 1.0)
        return a, (weights[0, -1] if weights is not None else None)


# ---- Train step (mirrors libidm/train/trainer.cpp) ---------------------------------------------


def train_options(run_dir):
    path = os.path.join(run_dir, "peer", "train_options.json")
    o = read_json(path) if os.path.exists(path) else {}
    return {"lr": o.get("lr", 1e-3), "weight_decay": o.get("weight_decay", 0.01),
            "smooth_l1_beta": o.get("smooth_l1_beta", 1.0), "grad_clip": o.get("grad_clip", 1.0)}


def trainer_loss(actions, target, valid_float, beta):
    per_elem = F.smooth_l1_loss(actions, target, reduction="none", beta=beta)
    return (per_elem.mean(-1) * valid_float).sum() / valid_float.sum().clamp_min(1.0)


def make_optimizer(model, opts):
    decay = [p for p in model.parameters() if p.requires_grad and p.dim() >= 2]
    no_decay = [p for p in model.parameters() if p.requires_grad and p.dim() < 2]
    return torch.optim.AdamW([{"params": decay, "weight_decay": opts["weight_decay"]},
                              {"params": no_decay, "weight_decay": 0.0}], lr=opts["lr"])


def train_step(model, optimizer, inp, opts):
    actions, _ = model(inp["images"], inp["masks"])
    loss = trainer_loss(actions, inp["target"], inp["valid_float"], opts["smooth_l1_beta"])
    optimizer.zero_grad()
    loss.backward()
    if opts["grad_clip"] > 0:
        nn.utils.clip_grad_norm_(model.parameters(), opts["grad_clip"])
    optimizer.step()
    return loss.item()


def head_step_setup(model, inp, opts):
    """The head step of training from the feature cache: the frozen encoder's features of the
    clip batch computed once without gradients (what the cache holds); AdamW (two groups) over
    the head's parameters only. Returns (step function, head parameters)."""
    b, k = inp["images"].shape[0], inp["images"].shape[1]
    with torch.no_grad():
        grid, global_, mask = model.encode_frame(flat(inp["images"]), flat(inp["masks"]))
    cached = (unflat(grid, b, k), unflat(global_, b, k), unflat(mask, b, k))
    named = [(n, p) for n, p in model.named_parameters()
             if p.requires_grad and not n.startswith("encoder.")]
    params = [p for _, p in named]
    optimizer = torch.optim.AdamW(
        [{"params": [p for p in params if p.dim() >= 2], "weight_decay": opts["weight_decay"]},
         {"params": [p for p in params if p.dim() < 2], "weight_decay": 0.0}], lr=opts["lr"])

    def step():
        actions, _ = model.head(*cached)
        loss = trainer_loss(actions, inp["target"], inp["valid_float"], opts["smooth_l1_beta"])
        optimizer.zero_grad()
        loss.backward()
        if opts["grad_clip"] > 0:
            nn.utils.clip_grad_norm_(params, opts["grad_clip"])
        optimizer.step()
        return loss.item()

    return step, params


def load_inputs(run_dir):
    inp = read_archive(os.path.join(run_dir, "peer", "input.pt"))
    inp["valid_float"] = inp["valid"].to(torch.float32)
    return inp


# ---- Modes -------------------------------------------------------------------------------------


def max_abs_diff(a, b):
    if a.shape != b.shape:
        return float("inf")
    return (a.to(torch.float64) - b.to(torch.float64)).abs().max().item() if a.numel() else 0.0


def compare(run_dir, write=True, with_grads=True):
    model, mean, std = load_run(run_dir)
    inp = load_inputs(run_dir)
    ref = read_archive(os.path.join(run_dir, "peer", "output.pt"))
    opts = train_options(run_dir)
    rows = []  # (name, max abs diff, tolerance)

    for name, m in model.named_modules():
        if isinstance(m, LineExtractor):
            rows.append((f"splat {name} (built vs loaded)", max_abs_diff(m.built_splat, m.splat),
                         1e-6))
    model.eval()
    with torch.no_grad():
        actions, weights = model(inp["images"], inp["masks"])
    rows.append(("actions", max_abs_diff(actions, ref["actions"]), TOLERANCE))
    if "dfa_weights" in ref:
        rows.append(("dfa_weights", max_abs_diff(weights, ref["dfa_weights"]), TOLERANCE))

    for mode in ("cached", "naive"):
        stream = StreamingIdm(model, mean, std)
        stream.mode = mode
        sa, sw = [], []
        for t in range(inp["stream_rgb"].shape[0]):
            a, w = stream.push(inp["stream_rgb"][t], inp["stream_mask"][t])
            sa.append(a)
            if w is not None:
                sw.append(w)
        rows.append((f"stream_actions ({mode} peer)",
                     max_abs_diff(torch.stack(sa), ref["stream_actions"]), TOLERANCE))
        if "stream_dfa" in ref:
            rows.append((f"stream_dfa ({mode} peer)",
                         max_abs_diff(torch.stack(sw), ref["stream_dfa"]), TOLERANCE))

    if not with_grads:
        return report(run_dir, rows, 0.0, write)

    model.train()
    actions, _ = model(inp["images"], inp["masks"])
    loss = trainer_loss(actions, inp["target"], inp["valid_float"], opts["smooth_l1_beta"])
    model.zero_grad()
    loss.backward()
    rows.append(("loss", max_abs_diff(loss.detach(), ref["loss"]), TOLERANCE))
    grads = {n: p.grad for n, p in model.named_parameters() if p.grad is not None}
    ref_grads = {n[len("grad."):]: t for n, t in ref.items() if n.startswith("grad.")}
    if set(grads) != set(ref_grads):
        print(f"FAIL: gradient names differ: only python {sorted(set(grads) - set(ref_grads))}, "
              f"only C++ {sorted(set(ref_grads) - set(grads))}")
        return 1
    # Gradients: 1e-4 relative to the largest |grad| of the tensor (at least 1e-4 absolute).
    worst_name, worst_rel, worst_abs = "", 0.0, 0.0
    for n, g in grads.items():
        d = max_abs_diff(g, ref_grads[n])
        rel = d / max(1.0, ref_grads[n].abs().max().item())
        if rel >= worst_rel:
            worst_name, worst_rel, worst_abs = n, rel, d
    rows.append((f"grads ({len(grads)} tensors; worst {worst_name}, rel.)", worst_rel, TOLERANCE))
    return report(run_dir, rows, worst_abs, write)


def report(run_dir, rows, worst_abs, write):
    ok = True
    print(f"{'output':58s} {'max |diff|':>12s} {'tol':>8s}")
    for name, d, tol in rows:
        good = d <= tol
        ok &= good
        print(f"{name:58s} {d:12.3e} {tol:8.0e} {'ok' if good else 'FAIL'}")
    result = {"ok": ok, "tolerance": TOLERANCE,
              "max_abs_diff": {name: d for name, d, _ in rows},
              "worst_grad_abs_diff": worst_abs}
    if write:
        with open(os.path.join(run_dir, "peer", "compare.json"), "w") as f:
            json.dump(result, f, indent=2)
    print("PASS: the PyTorch peer matches the C++ model" if ok else "FAIL: outputs differ")
    return 0 if ok else 1


def negative_control(run_dir):
    """The check must catch a plausible porting bug: ReLU where the C++ model has the exact GELU."""
    gelu = F.gelu
    F.gelu = lambda x, approximate="none": F.relu(x)  # also reaches nn.GELU
    try:
        print("negative control (ReLU for GELU), must FAIL:")
        rc = compare(run_dir, write=False, with_grads=False)
    finally:
        F.gelu = gelu
    if rc == 0:
        print("FAIL: the comparison did not detect the ReLU-for-GELU peer")
        return 1
    print("PASS: the comparison detects the ReLU-for-GELU peer")
    return 0


def timed(warmup, reps, fn):
    for _ in range(warmup):
        fn()
    ms = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ms.append((time.perf_counter() - t0) * 1e3)
    s = sorted(ms)
    return {"median_ms": s[len(s) // 2], "min_ms": s[0], "reps": len(s), "all_ms": ms}


def time_peer(run_dir, reps, stream_reps):
    model, mean, std = load_run(run_dir)
    inp = load_inputs(run_dir)
    opts = train_options(run_dir)
    model.train()
    optimizer = make_optimizer(model, opts)
    train = timed(2, reps, lambda: train_step(model, optimizer, inp, opts))
    step, _ = head_step_setup(model, inp, opts)
    head = timed(2, reps, step)
    model.eval()
    stream = StreamingIdm(model, mean, std)
    frames = inp["stream_rgb"].shape[0]
    counter = [0]

    def push():
        t = counter[0] % frames
        stream.push(inp["stream_rgb"][t], inp["stream_mask"][t])
        counter[0] += 1

    push_stats = timed(model.cfg["window"] + 2, stream_reps, push)
    result = {"side": "python", "line_conv": LineExtractor.line_conv_mode,
              "stream": StreamingIdm.mode,
              "threads": torch.get_num_threads(), "torch": torch.__version__,
              "train_step": train, "head_step": head, "stream_push": push_stats}
    name = "python_timing.json" if LineExtractor.line_conv_mode == "shifted" else \
        f"python_timing_{LineExtractor.line_conv_mode}.json"
    with open(os.path.join(run_dir, "peer", name), "w") as f:
        json.dump(result, f, indent=2)
    print(f"python threads={result['threads']} line_conv={LineExtractor.line_conv_mode} "
          f"train_step median {train['median_ms']:.2f} ms, "
          f"head_step median {head['median_ms']:.2f} ms, "
          f"stream_push median {push_stats['median_ms']:.3f} ms")
    return 0


def hook_flops(model, fn):
    """2 x multiply-adds of every Conv2d / Linear call and of the line convs during fn()."""
    total = collections.Counter()

    def conv_hook(m, args, out):
        macs = out.numel() * (m.in_channels // m.groups) * m.kernel_size[0] * m.kernel_size[1]
        total["conv2d"] += 2 * macs

    def linear_hook(m, args, out):
        total["linear"] += 2 * out.numel() * m.in_features

    handles = []
    for m in model.modules():
        if isinstance(m, nn.Conv2d):
            handles.append(m.register_forward_hook(conv_hook))
        elif isinstance(m, nn.Linear):
            handles.append(m.register_forward_hook(linear_hook))
    original = LineExtractor.line_conv

    def counted_line_conv(self, grid):
        y = original(self, grid)
        total["line_conv"] += 2 * y.numel() * len(self.cells)
        return y

    LineExtractor.line_conv = counted_line_conv
    try:
        fn()
    finally:
        LineExtractor.line_conv = original
        for h in handles:
            h.remove()
    return dict(total)


def profiler_flops(fn):
    """torch.profiler's with_flops total (conv2d, mm/addmm/bmm, mul/add) over fn()."""
    from torch.profiler import profile, ProfilerActivity
    with profile(activities=[ProfilerActivity.CPU], with_flops=True) as prof:
        fn()
    total, by_op = 0, collections.Counter()
    for e in prof.key_averages():
        if e.flops:
            total += e.flops
            by_op[e.key] += e.flops
    return total, dict(by_op)


def flops(run_dir):
    model, mean, std = load_run(run_dir)
    inp = load_inputs(run_dir)
    model.eval()
    stream = StreamingIdm(model, mean, std)
    stream.push(inp["stream_rgb"][0], inp["stream_mask"][0])  # ring filled: steady state next
    push = lambda: stream.push(inp["stream_rgb"][1], inp["stream_mask"][1])  # noqa: E731

    def forward():
        with torch.no_grad():
            model(inp["images"], inp["masks"])

    push_hook = hook_flops(model, push)
    StreamingIdm.mode = "naive"
    naive = StreamingIdm(model, mean, std)
    naive.push(inp["stream_rgb"][0], inp["stream_mask"][0])
    push_naive_hook = hook_flops(model, lambda: naive.push(inp["stream_rgb"][1],
                                                           inp["stream_mask"][1]))
    StreamingIdm.mode = "cached"
    fwd_hook = hook_flops(model, forward)
    push_prof, push_ops = profiler_flops(push)
    fwd_prof, fwd_ops = profiler_flops(forward)
    # Backward of a conv / linear = grad input + grad weight = 2x its forward multiply-adds (the
    # stem's grad input is not needed, ignored here): train step ~= 3x forward.
    fwd = sum(fwd_hook.values())
    result = {
        "method": "forward hooks on Conv2d/Linear (2 x MACs from the call's shapes) + the line "
                  "convs (2 x output elements x touched cells); train step = 3 x forward "
                  "(backward = 2 x forward); cross-check: torch.profiler with_flops=True "
                  "(forward only: conv2d, addmm/mm, mul, add)",
        "stream_push_flops": sum(push_hook.values()), "stream_push_by_kind": push_hook,
        "stream_push_naive_flops": sum(push_naive_hook.values()),
        "stream_push_naive_by_kind": push_naive_hook,
        "forward_batch_flops": fwd, "forward_batch_by_kind": fwd_hook,
        "train_step_flops": 3 * fwd,
        "profiler_stream_push_flops": push_prof, "profiler_forward_batch_flops": fwd_prof,
        "profiler_forward_by_op": fwd_ops,
        "batch": int(inp["images"].shape[0]), "window": model.cfg["window"],
    }
    with open(os.path.join(run_dir, "peer", "flops.json"), "w") as f:
        json.dump(result, f, indent=2)
    print(json.dumps({k: v for k, v in result.items() if k != "method"}, indent=1))
    return 0


def sgemm(n, reps=10):
    torch.manual_seed(0)
    a, b = torch.randn(n, n), torch.randn(n, n)
    torch.mm(a, b)
    best = 1e30
    for _ in range(reps):
        t0 = time.perf_counter()
        torch.mm(a, b)
        best = min(best, time.perf_counter() - t0)
    gflops = 2.0 * n ** 3 / best / 1e9
    print(json.dumps({"side": "python", "threads": torch.get_num_threads(), "n": n,
                      "gflops": round(gflops, 2)}))
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--run", help="run directory (bench_peer_reference --out, or a trained run)")
    ap.add_argument("--compare", action="store_true", help="check against DIR/peer/output.pt")
    ap.add_argument("--negative-control", action="store_true",
                    help="with --compare: also check that a ReLU-for-GELU peer fails it")
    ap.add_argument("--time", action="store_true", help="time a train step and a stream push")
    ap.add_argument("--flops", action="store_true", help="count FLOPs of both")
    ap.add_argument("--sgemm", type=int, default=0, help="SGEMM rate of torch.mm n x n")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--stream-reps", type=int, default=50)
    ap.add_argument("--stream", choices=["cached", "naive"], default="cached",
                    help="streaming as StreamingIdm does it now (cached per-frame descriptors), "
                         "or the whole Head over the ring of K frame features")
    ap.add_argument("--line-conv", choices=["shifted", "depthwise"], default="shifted",
                    help="line conv as the C++ model computes it, or as a depthwise conv2d")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    LineExtractor.line_conv_mode = args.line_conv
    StreamingIdm.mode = args.stream
    if args.sgemm:
        return sgemm(args.sgemm)
    if not args.run:
        ap.error("--run is required")
    if args.compare:
        rc = compare(args.run)
        return rc if rc or not args.negative_control else negative_control(args.run)
    if args.time:
        return time_peer(args.run, args.reps, args.stream_reps)
    if args.flops:
        return flops(args.run)
    ap.error("one of --compare, --time, --flops, --sgemm")


if __name__ == "__main__":
    sys.exit(main())
