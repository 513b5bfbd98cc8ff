#!/usr/bin/env python3
"""Train the learned road likelihood (a small U-Net) on SpaceNet Vegas road centrelines.

Offline, dev-time only: nothing at run time needs Python. The net maps the tracer's working
map (gray, about 1 m/px, normalised by the image's own mean and std) to P(road centreline) per
pixel: the target is exp(-d^2 / 2 sigma^2), d the distance to the nearest true centreline,
sigma = SIGMA_M. engine/aerial/road_likelihood.cpp runs the exported ONNX with OpenCV dnn and
the tracer (§3.2) weighs particles by it instead of the Gabor/NCC bank.

Inputs are the rasters `facadelab-cli eval trace --dump DIR` writes per tile:
  <tile>_input.pgm        the net's input as the engine computes it (roadNetInput), 16 bits
  <tile>_centre_dist.pgm  distance to the true centrelines, 0.1 px per level (255 = far)

k-fold BY TILE (--folds tile): roads_without_<tile>.onnx is trained on every tile but <tile>; eval
trace --evidence learned scores each tile only with the model that never saw it. roads.onnx (the
default model) is trained on all tiles.

SPATIAL FOLDS INSIDE A TILE (--folds region:N, N = 2 or 4): the working grid of a tile (H x W px)
is cut into N regions: N = 2 -> left (x < W//2) and right half; N = 4 -> quadrants, index
2*(y >= H//2) + (x >= W//2). roads_without_<tile>_region<N>_<k>.onnx is trained on every other
tile whole plus the regions of <tile> other than k, and every training crop (input AND target)
lies wholly outside region k dilated by --guard px: the model never saw a pixel of region k or of
the guard band around it. eval trace --folds region:N builds the tile's P raster from these models,
each pixel from the model of its own region (guard pixels belong to their region), so every P the
tracer reads comes from a model that never trained on any pixel within --guard px of it. The
regions are fixed by the grid (no randomness); crops and weights follow --seed.

Exact commands of the shipped models (resources/models/README.md; Debian's python3):
  facadelab-cli eval trace --dataset ../shared/data/spacenet_samples --evidence oracle --dump /tmp/roads_dump
  for t in vegas_rgb_roads vegas_pan_roads; do /usr/bin/python3 scripts/train_roads.py \
      --dump /tmp/roads_dump --out resources/models --steps 1000 --seed 5 --threads 1 --only without_$t; done
  /usr/bin/python3 scripts/train_roads.py --dump /tmp/roads_dump --out resources/models \
      --steps 800 --seed 5 --threads 1 --only all
  # region folds (roads_without_<tile>_region2_<k>.onnx; eval trace --folds region:2), one at a time:
  for t in vegas_rgb_roads vegas_pan_roads; do for k in 0 1; do /usr/bin/python3 scripts/train_roads.py \
      --dump /tmp/roads_dump --out resources/models --steps 800 --seed 5 --threads 1 \
      --folds region:2 --guard 16 --only without_${t}_region2_$k; done; done
"""
import argparse
import glob
import os
import random
import time

import numpy as np
import torch
import torch.nn as nn

SIGMA_M = 1.5   # target spread around the centreline, metres (the working map is ~1 m/px)
CROP = 96


def read_pgm(path):
    with open(path, "rb") as f:
        data = f.read()
    # P5 header: magic, width, height, maxval, each separated by whitespace (no comments here)
    parts = data.split(maxsplit=4)
    assert parts[0] == b"P5", path
    w, h, mx = int(parts[1]), int(parts[2]), int(parts[3])
    if mx < 256:
        return np.frombuffer(parts[4][: w * h], dtype=np.uint8).reshape(h, w)
    return np.frombuffer(parts[4][: 2 * w * h], dtype=">u2").reshape(h, w)  # 16-bit, big-endian


def block(cin, cout):
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class UNet(nn.Module):
    """4 levels (8-16-32-48 channels), two 3x3 conv + BN + ReLU per level, bilinear upsampling."""

    def __init__(self, ch=(8, 16, 32, 48)):
        super().__init__()
        self.enc = nn.ModuleList()
        cin = 1
        for c in ch:
            self.enc.append(block(cin, c))
            cin = c
        self.pool = nn.MaxPool2d(2)
        self.up = nn.Upsample(scale_factor=2, mode="bilinear", align_corners=False)
        self.dec = nn.ModuleList()
        for i in range(len(ch) - 1, 0, -1):
            self.dec.append(block(ch[i] + ch[i - 1], ch[i - 1]))
        self.head = nn.Conv2d(ch[0], 1, 1)

    def forward(self, x):
        skips = []
        for i, e in enumerate(self.enc):
            x = e(x)
            if i < len(self.enc) - 1:
                skips.append(x)
                x = self.pool(x)
        for d in self.dec:
            x = self.up(x)
            x = d(torch.cat([x, skips.pop()], 1))
        return torch.sigmoid(self.head(x))


def load_tiles(dump):
    tiles = {}
    for g in sorted(glob.glob(os.path.join(dump, "*_gray.pgm"))):
        name = os.path.basename(g)[: -len("_gray.pgm")]
        # The engine's own net input (roadNetInput: local contrast normalisation), 16 bits.
        img = (read_pgm(os.path.join(dump, name + "_input.pgm")).astype(np.float32) - 32768.0) / 1000.0
        dist = read_pgm(os.path.join(dump, name + "_centre_dist.pgm")).astype(np.float32) / 10.0
        target = np.exp(-dist * dist / (2 * SIGMA_M * SIGMA_M)).astype(np.float32)
        target[dist >= 25.4] = 0.0
        tiles[name] = (img, target)
    return tiles


def region_index(h, w, n):
    """Region of every pixel of an h x w grid (same rule as app/cli/eval_aerial_cmd.cpp)."""
    yy, xx = np.mgrid[0:h, 0:w]
    if n == 2:
        return (xx >= w // 2).astype(np.int32)
    if n == 4:
        return (2 * (yy >= h // 2) + (xx >= w // 2)).astype(np.int32)
    raise ValueError("region folds: N must be 2 or 4")


def crop_origins(allowed):
    """Top-left corners of every CROP x CROP window that lies wholly in `allowed`."""
    h, w = allowed.shape
    c = np.zeros((h + 1, w + 1), np.int64)
    c[1:, 1:] = np.cumsum(np.cumsum(allowed.astype(np.int64), 0), 1)
    s = c[CROP:, CROP:] - c[:-CROP, CROP:] - c[CROP:, :-CROP] + c[:-CROP, :-CROP]
    ys, xs = np.nonzero(s == CROP * CROP)
    return list(zip(ys.tolist(), xs.tolist()))


def held_out_allowed(shape, n, k, guard):
    """Pixels a model without region k may train on: outside region k dilated by `guard` px."""
    h, w = shape
    held = region_index(h, w, n) == k
    c = np.zeros((h + 1, w + 1), np.int64)
    c[1:, 1:] = np.cumsum(np.cumsum(held.astype(np.int64), 0), 1)
    y0 = np.clip(np.arange(h) - guard, 0, h)
    y1 = np.clip(np.arange(h) + guard + 1, 0, h)
    x0 = np.clip(np.arange(w) - guard, 0, w)
    x1 = np.clip(np.arange(w) + guard + 1, 0, w)
    box = (c[y1][:, x1] - c[y0][:, x1] - c[y1][:, x0] + c[y0][:, x0])
    return box == 0


def batch(tiles, names, rng, n, origins=None):
    xs, ys = [], []
    for _ in range(n):
        name = names[rng.randrange(len(names))]
        img, tgt = tiles[name]
        h, w = img.shape
        if origins is not None and name in origins:
            y0, x0 = origins[name][rng.randrange(len(origins[name]))]
        else:
            y0, x0 = rng.randrange(h - CROP + 1), rng.randrange(w - CROP + 1)
        x = img[y0:y0 + CROP, x0:x0 + CROP]
        y = tgt[y0:y0 + CROP, x0:x0 + CROP]
        k = rng.randrange(4)
        x, y = np.rot90(x, k), np.rot90(y, k)
        if rng.random() < 0.5:
            x, y = x[:, ::-1], y[:, ::-1]
        # gain / bias / gamma-like jitter: the other tile's sensor and stretch differ
        x = x * rng.uniform(0.7, 1.3) + rng.uniform(-0.3, 0.3)
        if rng.random() < 0.2:
            x = -x  # a contrast-inverted look: bright roads as well as dark ones (M2 vs M1, §3.2.2)
        xs.append(np.ascontiguousarray(x))
        ys.append(np.ascontiguousarray(y))
    return torch.from_numpy(np.stack(xs)[:, None]), torch.from_numpy(np.stack(ys)[:, None])


def train(tiles, names, steps, seed, out_path, log, origins=None):
    torch.manual_seed(seed)
    rng = random.Random(seed)
    net = UNet()
    opt = torch.optim.Adam(net.parameters(), lr=2e-3)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    t0 = time.time()
    for step in range(steps):
        x, y = batch(tiles, names, rng, 8, origins)
        p = net(x)
        # Positives are rare (a 1.5 m band): weight them so the net does not answer 0 everywhere.
        w = 1.0 + 9.0 * y
        loss = (nn.functional.binary_cross_entropy(p, y, reduction="none") * w).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if step % 100 == 0 or step == steps - 1:
            log(f"{os.path.basename(out_path)} step {step} loss {loss.item():.4f} {time.time() - t0:.0f} s")
    net.eval()
    dummy = torch.zeros(1, 1, 128, 128)
    torch.onnx.export(net, dummy, out_path, opset_version=11, input_names=["gray"],
                      output_names=["p"], dynamic_axes={"gray": {2: "h", 3: "w"}, "p": {2: "h", 3: "w"}})
    return net, time.time() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dump", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--steps", type=int, default=1200)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--only", default="",
                    help="train only this model (without_<tile>, without_<tile>_region<N>_<k> or all)")
    ap.add_argument("--folds", default="tile", help="tile (k-fold by tile) or region:N (N = 2 or 4)")
    ap.add_argument("--guard", type=int, default=16,
                    help="region folds: px around the held-out region no training crop touches")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    tiles = load_tiles(a.dump)
    assert len(tiles) >= 2, "need at least two tiles for k-fold by tile"
    os.makedirs(a.out, exist_ok=True)
    log = lambda m: print(m, flush=True)
    if a.folds == "tile":
        jobs = [("without_" + t, [n for n in tiles if n != t], None) for t in tiles]
        jobs.append(("all", list(tiles), None))
    elif a.folds.startswith("region:"):
        nreg = int(a.folds.split(":")[1])
        assert nreg in (2, 4), "region folds: N must be 2 or 4"
        assert a.guard >= 0
        jobs = []
        for t in tiles:
            for k in range(nreg):
                allowed = held_out_allowed(tiles[t][0].shape, nreg, k, a.guard)
                orig = crop_origins(allowed)
                assert orig, f"{t}: no {CROP} px crop outside region {k} + guard {a.guard}"
                jobs.append((f"without_{t}_region{nreg}_{k}", list(tiles), {t: orig}))
    else:
        raise SystemExit("--folds: tile or region:N")
    for tag, names, origins in jobs:
        if a.only and a.only != tag:
            continue
        out = os.path.join(a.out, "roads.onnx" if tag == "all" else f"roads_{tag}.onnx")
        if origins:
            log(f"{tag}: " + ", ".join(f"{t} {len(o)} crop origins outside the held-out region"
                                        for t, o in origins.items()))
        net, secs = train(tiles, names, a.steps, a.seed, out, log, origins)
        log(f"{out}: trained on {names} in {secs:.0f} s")


if __name__ == "__main__":
    main()
