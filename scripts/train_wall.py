#!/usr/bin/env python3
"""Train the learned wall likelihood (a small U-Net) on CMP `facade` + Paris Art-Deco `wall`.

Offline, dev-time only: nothing at run time needs Python. The net predicts, per pixel, whether
the pixel is wall (CMP class `facade`, Paris Art-Deco class `wall`; Paris void pixels carry no
loss). The engine (engine/semantics/wall_net.cpp) runs it with OpenCV dnn through the window
evidence's model loader (the same net, input normalisation and padding as
scripts/train_windows.py, whose code this reuses) and uses the map as the seed and gate of
§6.3's colour GMM. LabelMeFacade is never trained on: it is an evaluation set only.

k-fold BY IMAGE: CMP images keep the folds of the window models (resources/models/
windows_folds.csv, so that an end-to-end evaluation scores each image with a window model and a
wall model that both never saw it); Paris images get a seeded split. The split is written to
OUT/wall_folds.csv (image,fold); wall_foldK.onnx is trained on every fold but K.

Exact command of the shipped models (see resources/models/README.md; Debian's python3):
  /usr/bin/python3 scripts/train_wall.py --cmp ../shared/data/cmp_facade_base \
      --paris ../shared/data/paris_artdeco --out resources/models --folds 2 --steps 500 \
      --final --seed 23 --threads 1
"""
import argparse
import csv
import os
import random
import sys
import tempfile
import time

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from train_windows import MEAN, SCALE, UNet, export, read_raw, run_prep  # noqa: E402

LONG_SIDE = 192  # the wall is a coarse region: a seventh of the window net's pixels
CROP = 128       # a multiple of 16 (three poolings); two thirds of the photo, so the net sees sky and street
CHANNELS = (8, 16, 32, 64)  # narrower than the window net: 2 CPU cores shared by five engineers
CMP_FACADE_BGR = (255, 0, 0)
PARIS_WALL, PARIS_VOID = 4, 255
PARIS_WEIGHT = 3.0  # Paris is 14 photos against 328: drawn 3x as often per photo


def load_set(images, labels, cache, tag, decode):
    """images/labels: lists of paths; decode(label BGR array) -> (target, weight) float32 maps."""
    run_prep(images, LONG_SIDE, cache, os.path.join(cache, tag + "_img"))
    run_prep(labels, LONG_SIDE, cache, os.path.join(cache, tag + "_lab"), nearest=True)
    items = []
    for ip, lp in zip(images, labels):
        n = os.path.splitext(os.path.basename(ip))[0]
        img, _, _ = read_raw(os.path.join(cache, tag + "_img", n + ".raw"))
        lab, _, _ = read_raw(os.path.join(cache, tag + "_lab", os.path.splitext(os.path.basename(lp))[0] + ".raw"))
        if lab.shape != img.shape:
            raise SystemExit(f"{lp}: label map is not the size of its image")
        target, weight = decode(lab)
        pr, pc = max(0, CROP - img.shape[0]), max(0, CROP - img.shape[1])
        if pr or pc:  # small photos padded to the crop (replicated border, no loss there)
            img = np.pad(img, ((0, pr), (0, pc), (0, 0)), mode="edge")
            target = np.pad(target, ((0, pr), (0, pc)))
            weight = np.pad(weight, ((0, pr), (0, pc)))
        items.append((n, torch.from_numpy(np.ascontiguousarray(img.transpose(2, 0, 1))).float(),
                      torch.from_numpy(np.stack([target, weight]))))
    return items


def decode_cmp(lab):
    t = np.all(np.abs(lab.astype(np.int16) - np.array(CMP_FACADE_BGR)) <= 2, axis=2).astype(np.float32)
    return t, np.ones_like(t)


def decode_paris(lab):
    ids = lab[:, :, 0]
    return (ids == PARIS_WALL).astype(np.float32), (ids != PARIS_VOID).astype(np.float32)


def sample_batch(items, weights, rng, batch):
    xs, ys = [], []
    for _ in range(batch):
        _, img, tw = rng.choices(items, weights)[0]
        s = rng.uniform(0.8, 1.25)  # scale jitter
        size = min(int(CROP * s), img.shape[1], img.shape[2])
        r = rng.randrange(img.shape[1] - size + 1)
        c = rng.randrange(img.shape[2] - size + 1)
        x = img[:, r:r + size, c:c + size].unsqueeze(0)
        y = tw[:, r:r + size, c:c + size].unsqueeze(0)
        if size != CROP:
            x = F.interpolate(x, size=(CROP, CROP), mode="bilinear", align_corners=False)
            y = F.interpolate(y, size=(CROP, CROP), mode="nearest")
        if rng.random() < 0.5:
            x, y = x.flip(3), y.flip(3)
        gain, bias = rng.uniform(0.7, 1.3), rng.uniform(-30, 30)
        tint = torch.tensor([rng.uniform(0.9, 1.1) for _ in range(3)]).view(1, 3, 1, 1)  # white balance
        xs.append((x * gain * tint + bias).clamp(0, 255))
        ys.append(y)
    y = torch.cat(ys)
    return (torch.cat(xs) - MEAN) * SCALE, y[:, :1], y[:, 1:]


def train_one(items, weights, steps, seed, log, tag):
    torch.manual_seed(seed)
    rng = random.Random(seed)
    net = UNet(CHANNELS)
    opt = torch.optim.Adam(net.parameters(), lr=2e-3)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=2e-3, total_steps=steps, pct_start=0.1)
    net.train()
    t0 = time.time()
    avg = None
    for step in range(1, steps + 1):
        x, y, w = sample_batch(items, weights, rng, 8)
        logits = net(x)
        bce = (F.binary_cross_entropy_with_logits(logits, y, reduction="none") * w).sum() / w.sum().clamp(min=1)
        p = torch.sigmoid(logits) * w
        dice = 1 - (2 * (p * y).sum() + 1) / (p.sum() + (y * w).sum() + 1)  # soft IoU-like term: the score is IoU
        loss = bce + 0.5 * dice
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        avg = loss.item() if avg is None else 0.98 * avg + 0.02 * loss.item()
        if step % 25 == 0 or step == steps:
            print(f"[{tag}] step {step}/{steps} loss {avg:.4f} {time.time() - t0:.0f}s", file=log, flush=True)
    return net, time.time() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cmp", required=True, help="cmp_facade_base folder (base/*.jpg, base/*.png)")
    ap.add_argument("--paris", default="", help="paris_artdeco folder (images/, labels/); optional")
    ap.add_argument("--out", default="resources/models")
    ap.add_argument("--cmp-folds", default="resources/models/windows_folds.csv",
                    help="image,fold of the CMP photos (the window models' split)")
    ap.add_argument("--folds", type=int, default=2)
    ap.add_argument("--steps", type=int, default=500, help="training steps per model (batch 8)")
    ap.add_argument("--seed", type=int, default=23)
    ap.add_argument("--final", action="store_true", help="also train wall.onnx on every image")
    ap.add_argument("--only-fold", type=int, default=-1, help="train just this fold's model (-2: none)")
    ap.add_argument("--cache", default=os.path.join(tempfile.gettempdir(), "facadelab_wall_cache"))
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    os.makedirs(args.out, exist_ok=True)
    log = sys.stdout
    names = sorted(f[:-4] for f in os.listdir(os.path.join(args.cmp, "base")) if f.endswith(".jpg"))
    items = load_set([os.path.join(args.cmp, "base", n + ".jpg") for n in names],
                     [os.path.join(args.cmp, "base", n + ".png") for n in names], args.cache, "cmp", decode_cmp)
    weights = [1.0] * len(items)
    fold_of = {}
    with open(args.cmp_folds) as f:
        for row in csv.DictReader(f):
            fold_of[row["image"]] = int(row["fold"]) % args.folds
    rng = random.Random(args.seed)
    for n in names:
        if n not in fold_of:
            fold_of[n] = rng.randrange(args.folds)
    if args.paris:
        pn = sorted(f[:-4] for f in os.listdir(os.path.join(args.paris, "images")) if f.endswith(".png"))
        items += load_set([os.path.join(args.paris, "images", n + ".png") for n in pn],
                          [os.path.join(args.paris, "labels", n + ".png") for n in pn], args.cache, "paris", decode_paris)
        weights += [PARIS_WEIGHT] * len(pn)
        order = list(range(len(pn)))
        random.Random(args.seed).shuffle(order)
        for k, i in enumerate(order):
            fold_of[pn[i]] = k % args.folds
    with open(os.path.join(args.out, "wall_folds.csv"), "w") as f:
        f.write("image,fold\n")
        for it in items:
            f.write(f"{it[0]},{fold_of[it[0]]}\n")
    print(f"{len(items)} images, {args.folds} folds by image", file=log, flush=True)
    total = 0.0
    for k in range(args.folds):
        if args.only_fold != -1 and k != args.only_fold:
            continue
        sel = [i for i, it in enumerate(items) if fold_of[it[0]] != k]
        net, secs = train_one([items[i] for i in sel], [weights[i] for i in sel], args.steps, args.seed + k, log, f"fold {k}")
        total += secs
        export(net, os.path.join(args.out, f"wall_fold{k}.onnx"))
        print(f"fold {k}: trained on {len(sel)} images in {secs:.0f}s", file=log, flush=True)
    if args.final:
        net, secs = train_one(items, weights, args.steps, args.seed + 100, log, "final")
        total += secs
        export(net, os.path.join(args.out, "wall.onnx"))
        print(f"final: trained on {len(items)} images in {secs:.0f}s", file=log, flush=True)
    print(f"total training wall time {total:.0f}s", file=log, flush=True)


if __name__ == "__main__":
    main()
