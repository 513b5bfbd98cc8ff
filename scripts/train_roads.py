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

k-fold BY TILE: roads_without_<tile>.onnx is trained on every tile but <tile>; eval trace
--evidence learned scores each tile only with the model that never saw it. roads.onnx (the
default model) is trained on all tiles.

Exact commands of the shipped models (resources/models/README.md; Debian's python3):
  facadelab-cli eval trace --dataset ../shared/data/spacenet_samples --evidence oracle --dump /tmp/roads_dump
  for t in vegas_rgb_roads vegas_pan_roads; do /usr/bin/python3 scripts/train_roads.py \
      --dump /tmp/roads_dump --out resources/models --steps 1000 --seed 5 --threads 1 --only without_$t; done
  /usr/bin/python3 scripts/train_roads.py --dump /tmp/roads_dump --out resources/models \
      --steps 800 --seed 5 --threads 1 --only all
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


def batch(tiles, names, rng, n):
    xs, ys = [], []
    for _ in range(n):
        img, tgt = tiles[names[rng.randrange(len(names))]]
        h, w = img.shape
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


def train(tiles, names, steps, seed, out_path, log):
    torch.manual_seed(seed)
    rng = random.Random(seed)
    net = UNet()
    opt = torch.optim.Adam(net.parameters(), lr=2e-3)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    t0 = time.time()
    for step in range(steps):
        x, y = batch(tiles, names, rng, 8)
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
    ap.add_argument("--only", default="", help="train only this model (without_<tile> or all)")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    tiles = load_tiles(a.dump)
    assert len(tiles) >= 2, "need at least two tiles for k-fold by tile"
    os.makedirs(a.out, exist_ok=True)
    log = lambda m: print(m, flush=True)
    jobs = [("without_" + t, [n for n in tiles if n != t]) for t in tiles] + [("all", list(tiles))]
    for tag, names in jobs:
        if a.only and a.only != tag:
            continue
        out = os.path.join(a.out, "roads.onnx" if tag == "all" else f"roads_{tag}.onnx")
        net, secs = train(tiles, names, a.steps, a.seed, out, log)
        log(f"{out}: trained on {names} in {secs:.0f} s")


if __name__ == "__main__":
    main()
