#!/usr/bin/env python3
"""Train the learned wall likelihood (a small U-Net) on CMP `facade` + Paris Art-Deco `wall`.

Offline, dev-time only: nothing at run time needs Python. The net predicts, per pixel, whether
the pixel is wall (CMP class `facade`, Paris Art-Deco class `wall`; Paris void pixels carry no
loss). The engine (engine/semantics/wall_evidence.cpp) runs it with OpenCV dnn through the window
evidence's model loader (input normalisation and padding as
scripts/train_windows.py, whose code this reuses) and uses the map as the seed and gate of
§6.3's colour GMM. LabelMeFacade is never trained on: it is an evaluation set only.

k-fold BY IMAGE: CMP images keep the folds of the window models (resources/models/
windows_folds.csv, so that an end-to-end evaluation scores each image with a window model and a
wall model that both never saw it); Paris images get a seeded split. The split is written to
OUT/wall_folds.csv (image,fold); wall_foldK.onnx is trained on every fold but K.

Exact command of the shipped models (see resources/models/README.md; Debian's python3), one
fold after the other (one training process at a time):
  for f in 0 1; do /usr/bin/python3 scripts/train_wall.py --cmp ../shared/data/cmp_facade_base \
      --paris ../shared/data/paris_artdeco --out OUT --folds 2 --steps 1500 --batch 4 \
      --only-fold $f --seed 23 --threads 1; done
then OUT/wall_fold{0,1}.onnx and OUT/wall_folds.csv are copied to resources/models/ (the
.ckpt files are the resumable training state, not shipped). --final (a model on all images)
was not run for lack of CPU time: wall.onnx is a copy of wall_fold0.onnx (README).

--classes 5 (a 5-class head warm-started from the binary net: wall, ornament, opening, street
level, other) was tried for 600 more steps per fold and is NOT shipped: on the held-out photos
it was no better than the binary net (README, "multi-class head").

--context 4 (session 7): four dilated residual blocks at the body's deepest level, warm-started
from the binary fold models (the blocks start as the identity), 1000 more steps at 256 px crops;
the held-out diagnosis it answers (the net underfits: 0.59 IoU on its own training photos, 0.53
on the held-out ones, half of the error missed wall) and its numbers are in the README.
"""
import argparse
import csv
import math
import os
import random
import sys
import tempfile
import time

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import torch.nn as nn  # noqa: E402
from train_windows import MEAN, SCALE, UNet, block, export, read_raw, run_prep  # noqa: E402

# The working scale: at 192 px the wall strips between the windows of a CMP photo are 1-3 px
# wide and vanish; at 320 px they are 3-6 px. The U-Net body runs at half of it (WallNet).
LONG_SIDE = 320
CROP = 192       # a multiple of 16; 60 % of the long side, so a crop shows sky or street with the wall
CHANNELS = (16, 32, 64, 128)  # the body's levels (at LONG_SIDE / 2 px)
FULL = 8         # channels of the full-resolution stem and head
CMP_FACADE_BGR = (255, 0, 0)
PARIS_WALL, PARIS_VOID = 4, 255
PARIS_WEIGHT = 3.0  # Paris is 14 photos against 328: drawn 3x as often per photo
# --aug light (session 8): the photometric and perspective jitter of `full` halved. With the full
# jitter the nets fit only 0.59-0.66 IoU of their own training photos after 4,000 steps, while a
# warm net fits 20 of them to 0.84 in 400 unaugmented steps: the jitter, not the capacity, held
# the fit back. 1,100 light steps raised the fit (CMP 0.61 -> 0.65) but not the held-out CMP
# score, and cost the oblique street photos (LabelMe -0.04): tried, not shipped (README).
AUG = {"full": dict(persp=0.6, gain=(0.6, 1.4), bias=40, tint=0.15, sat=(0.3, 1.5), perm=0.3, blur=0.2),
       "light": dict(persp=0.3, gain=(0.8, 1.2), bias=20, tint=0.08, sat=(0.65, 1.25), perm=0.1, blur=0.1)}
AUG_MODE = "full"
# --classes 5: the net also tells apart what CMP does not call `facade` although it is masonry of
# the facade (cornice, sill, deco, molding, pillar), the openings (window, blind, balcony), the
# street level (door, shop) and the rest (CMP background; Paris sky, roof). A binary wall target
# lumps ornament, shop fronts and sky into one "not wall" class; the separate classes make the
# features learn CMP's semantics. The exported model still outputs one channel, P(wall) (the
# softmax's class 0), so the engine's loader does not change.
N_CLASSES = 5
CMP_CLASS_BGR = {  # label-map colour (BGR) -> class: 0 wall, 1 ornament, 2 opening, 3 street level, 4 other
    (255, 0, 0): 0,                                                          # facade
    (255, 255, 0): 1, (170, 255, 85): 1, (0, 170, 255): 1, (0, 85, 255): 1,  # cornice, sill, deco, molding
    (0, 0, 255): 1,                                                          # pillar
    (255, 85, 0): 2, (0, 255, 255): 2, (85, 255, 170): 2,                    # window, blind, balcony
    (255, 170, 0): 3, (0, 0, 170): 3,                                        # door, shop
    (170, 0, 0): 4,                                                          # background
}
PARIS_CLASS = {4: 0, 3: 2, 2: 2, 0: 3, 1: 3, 5: 4, 6: 4}  # wall, window, balcony, door, shop, sky, roof


class WallNet(nn.Module):
    """A U-Net body at half the working scale between a full-resolution stem and head.

    The body (the window net's UNet with CHANNELS) does the context at LONG_SIDE / 2 px, where
    it costs a quarter; the full-resolution stem features are concatenated again before the
    head, so thin wall strips and the window edges stay sharp. Output 1 channel, P(wall) as a
    logit (sigmoid in the exported model), of the input's size; input a multiple of 16 px.
    """

    def __init__(self, ch=CHANNELS, full=FULL, classes=1, context=0):
        super().__init__()
        self.classes = classes
        self.stem = nn.Sequential(nn.Conv2d(3, full, 3, padding=1, bias=False), nn.BatchNorm2d(full), nn.ReLU(inplace=True))
        self.down = nn.Sequential(nn.Conv2d(full, ch[0], 3, stride=2, padding=1, bias=False), nn.BatchNorm2d(ch[0]),
                                  nn.ReLU(inplace=True))
        self.body = UNet(ch)
        self.body.enc[0] = block(ch[0], ch[0])
        self.body.head = nn.Identity()
        self.up = nn.Upsample(scale_factor=2, mode="bilinear", align_corners=False)
        self.fuse = block(ch[0] + full, full)
        self.head = nn.Conv2d(full, classes, 1)
        self.export_sigmoid = False
        # --context N: N residual blocks of dilated 3x3 convolutions (dilation 1, 2, 4, 8, ...) at
        # the body's deepest level (1/16 of the working scale), so a pixel sees most of the photo:
        # whether it is this facade's wall or a neighbour's, the sky or the street. Each block's
        # last BatchNorm starts at zero gain, so a warm-started net computes exactly its old
        # function at step 0 and the blocks only add what the loss asks for.
        self.context = nn.ModuleList()
        for i in range(context):
            d = 2 ** i
            blk = nn.Sequential(nn.Conv2d(ch[-1], ch[-1], 3, padding=d, dilation=d, bias=False), nn.BatchNorm2d(ch[-1]),
                                nn.ReLU(inplace=True),
                                nn.Conv2d(ch[-1], ch[-1], 3, padding=d, dilation=d, bias=False), nn.BatchNorm2d(ch[-1]))
            nn.init.zeros_(blk[4].weight)
            self.context.append(blk)

    def run_body(self, x):
        # the window UNet's forward (scripts/train_windows.py) with the context blocks after its
        # deepest encoder level
        b = self.body
        skips = []
        for i, e in enumerate(b.enc):
            x = e(x)
            if i < len(b.enc) - 1:
                skips.append(x)
                x = b.pool(x)
        for blk in self.context:
            x = F.relu(x + blk(x))
        for d in b.dec:
            x = d(torch.cat([b.up(x), skips.pop()], 1))
        return x

    def forward(self, x):
        f = self.stem(x)
        x = self.head(self.fuse(torch.cat([self.up(self.run_body(self.down(f))), f], 1)))
        if not self.export_sigmoid:
            return x
        # exported: P(wall) alone (multi-class: the softmax's wall channel)
        return torch.sigmoid(x) if self.classes == 1 else torch.softmax(x, 1)[:, :1]


def load_set(images, labels, cache, tag, decode):
    """images/labels: lists of paths; decode(label BGR array) -> (target, weight) float32 maps."""
    tag = f"{tag}{LONG_SIDE}"  # the cache holds one folder per working scale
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


def decode_cmp_classes(lab):
    """(class id as float, weight): pixels of a colour outside the palette carry no loss."""
    cls = np.zeros(lab.shape[:2], np.float32)
    known = np.zeros(lab.shape[:2], bool)
    d = lab.astype(np.int16)
    for bgr, c in CMP_CLASS_BGR.items():
        m = np.all(np.abs(d - np.array(bgr)) <= 2, axis=2)
        cls[m], known[m] = c, True
    return cls, known.astype(np.float32)


def decode_paris_classes(lab):
    ids = lab[:, :, 0]
    cls = np.zeros(ids.shape, np.float32)
    known = np.zeros(ids.shape, bool)
    for i, c in PARIS_CLASS.items():
        cls[ids == i], known[ids == i] = c, True
    return cls, known.astype(np.float32)


def perspective_grid(rng, size):
    """A sampling grid (1, size, size, 2) of a random homography near the identity: the crop as
    seen from a camera turned by up to ~15 degrees and rolled by up to 5 (oblique street photos
    such as LabelMeFacade's), in grid_sample's [-1, 1] coordinates."""
    ang = math.radians(rng.uniform(-5, 5))
    sc = rng.uniform(0.9, 1.1)
    a, b = sc * math.cos(ang), -sc * math.sin(ang)
    sh = rng.uniform(-0.1, 0.1)
    H = torch.tensor([[a, b + sh, 0.0], [-b, a, 0.0],
                      [rng.uniform(-0.25, 0.25), rng.uniform(-0.15, 0.15), 1.0]], dtype=torch.float32)
    t = torch.linspace(-1, 1, size)
    gy, gx = torch.meshgrid(t, t, indexing="ij")
    p = torch.stack([gx, gy, torch.ones_like(gx)], -1) @ H.T
    return (p[..., :2] / p[..., 2:].clamp(min=0.2)).unsqueeze(0)


def sample_batch(items, weights, rng, batch):
    xs, ys = [], []
    a = AUG[AUG_MODE]
    for _ in range(batch):
        _, img, tw = rng.choices(items, weights)[0]
        s = rng.uniform(0.75, 1.35)  # scale jitter
        size = min(int(CROP * s), img.shape[1], img.shape[2])
        r = rng.randrange(img.shape[1] - size + 1)
        c = rng.randrange(img.shape[2] - size + 1)
        x = img[:, r:r + size, c:c + size].unsqueeze(0)
        y = tw[:, r:r + size, c:c + size].unsqueeze(0)
        if rng.random() < a["persp"]:  # perspective: the label maps are of near-frontal photos
            g = perspective_grid(rng, CROP)
            x = F.grid_sample(x, g, mode="bilinear", padding_mode="border", align_corners=False)
            # outside the source crop: no loss (the weight channel samples as 0 there)
            y = F.grid_sample(y, g, mode="nearest", padding_mode="zeros", align_corners=False)
        elif size != CROP:
            x = F.interpolate(x, size=(CROP, CROP), mode="bilinear", align_corners=False)
            y = F.interpolate(y, size=(CROP, CROP), mode="nearest")
        if rng.random() < 0.5:
            x, y = x.flip(3), y.flip(3)
        gain, bias = rng.uniform(*a["gain"]), rng.uniform(-a["bias"], a["bias"])
        tint = torch.tensor([rng.uniform(1 - a["tint"], 1 + a["tint"]) for _ in range(3)]).view(1, 3, 1, 1)  # white balance
        x = x * gain * tint + bias
        grey = x.mean(1, keepdim=True)
        sat = rng.uniform(*a["sat"])  # saturation: a wall of a colour outside the training photos
        x = grey + sat * (x - grey)
        if rng.random() < a["perm"]:  # hue: the colour planes permuted (a blue wall looks like an ochre one)
            x = x[:, torch.randperm(3, generator=torch.Generator().manual_seed(rng.randrange(1 << 30)))]
        if rng.random() < a["blur"]:  # defocus / JPEG softness of small photos
            x = F.avg_pool2d(F.pad(x, (1, 1, 1, 1), mode="replicate"), 3, stride=1)
        xs.append(x.clamp(0, 255))
        ys.append(y)
    y = torch.cat(ys)
    return (torch.cat(xs) - MEAN) * SCALE, y[:, :1], y[:, 1:]


def train_one(items, weights, args, seed, log, tag, out_path):
    """One model on `items`, the one-cycle schedule of args.steps, stopped after args.stop_at
    steps (0 = all). Every args.checkpoint steps the state (net, optimiser, schedule, RNGs) goes
    to out_path + ".ckpt" and the model so far is exported to out_path, so a run cut short
    still leaves a usable model; --resume continues from the checkpoint."""
    torch.manual_seed(seed + args.seed_offset)
    rng = random.Random(seed + args.seed_offset)
    net = WallNet(classes=args.classes, context=args.context)
    opt = torch.optim.Adam(net.parameters(), lr=args.lr)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=args.steps, pct_start=0.1)
    first, avg, spent = 1, None, 0.0
    ckpt = out_path + ".ckpt"
    init = args.init.replace("{k}", tag.split()[-1]) if args.init else ""
    if init and not (args.resume and os.path.exists(ckpt)):
        # warm start: an earlier run's weights under a new schedule, so a model whose loss was
        # still falling at the end of its schedule can be trained on in a later session
        st = torch.load(init)["net"]
        if args.classes > 1 and st["head.weight"].shape[0] == 1:
            # a binary model's weights: its wall logit z becomes class 0's, the other classes
            # start at logit -log(C-1) with zero weights, so P(wall) = sigmoid(z) at step 0
            w0, b0 = st["head.weight"], st["head.bias"]
            st["head.weight"] = torch.cat([w0, torch.zeros((args.classes - 1,) + tuple(w0.shape[1:]))])
            st["head.bias"] = torch.cat([b0, torch.full((args.classes - 1,), -math.log(args.classes - 1))])
        missing, unexpected = net.load_state_dict(st, strict=False)
        if unexpected or any(not k.startswith("context.") for k in missing):
            raise SystemExit(f"{init}: not a WallNet of this shape ({unexpected or missing})")
        print(f"[{tag}] weights from {init}", file=log, flush=True)
    if args.resume and os.path.exists(ckpt):
        st = torch.load(ckpt)
        net.load_state_dict(st["net"])
        opt.load_state_dict(st["opt"])
        sched.load_state_dict(st["sched"])
        rng.setstate(st["rng"])
        torch.set_rng_state(st["torch_rng"])
        first, avg, spent = st["step"] + 1, st["avg"], st["spent"]
        print(f"[{tag}] resumed at step {first}", file=log, flush=True)
    last = args.stop_at if args.stop_at else args.steps
    net.train()
    t0 = time.time() - spent
    for step in range(first, last + 1):
        x, y, w = sample_batch(items, weights, rng, args.batch)
        logits = net(x)
        if args.classes == 1:
            bce = (F.binary_cross_entropy_with_logits(logits, y, reduction="none") * w).sum() / w.sum().clamp(min=1)
            p = torch.sigmoid(logits) * w
        else:  # y holds the class id; the Dice term stays on the wall (the score is wall IoU)
            bce = (F.cross_entropy(logits, y[:, 0].round().long(), reduction="none") * w[:, 0]).sum() \
                / w.sum().clamp(min=1)
            p = torch.softmax(logits, 1)[:, :1] * w
            y = (y.round() == 0).float()
        dice = 1 - (2 * (p * y * w).sum() + 1) / (p.sum() + (y * w).sum() + 1)  # soft IoU-like term: the score is IoU
        loss = bce + 0.5 * dice
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        avg = loss.item() if avg is None else 0.98 * avg + 0.02 * loss.item()
        if step % 25 == 0 or step == last:
            print(f"[{tag}] step {step}/{args.steps} loss {avg:.4f} {time.time() - t0:.0f}s", file=log, flush=True)
        if step % args.checkpoint == 0 or step == last:
            torch.save({"net": net.state_dict(), "opt": opt.state_dict(), "sched": sched.state_dict(),
                        "rng": rng.getstate(), "torch_rng": torch.get_rng_state(), "step": step, "avg": avg,
                        "spent": time.time() - t0}, ckpt)
            export(net, out_path)
            net.train()
    return net, time.time() - t0


def main():
    global CROP, AUG_MODE
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cmp", required=True, help="cmp_facade_base folder (base/*.jpg, base/*.png)")
    ap.add_argument("--paris", default="", help="paris_artdeco folder (images/, labels/); optional")
    ap.add_argument("--out", default="resources/models")
    ap.add_argument("--cmp-folds", default="resources/models/windows_folds.csv",
                    help="image,fold of the CMP photos (the window models' split)")
    ap.add_argument("--folds", type=int, default=2)
    ap.add_argument("--steps", type=int, default=1600, help="training steps per model: the LR schedule")
    ap.add_argument("--stop-at", type=int, default=0, help="stop after this many steps of the schedule (0 = all)")
    ap.add_argument("--batch", type=int, default=6)
    ap.add_argument("--lr", type=float, default=2e-3, help="max LR of the one-cycle schedule")
    ap.add_argument("--checkpoint", type=int, default=100, help="checkpoint + export every this many steps")
    ap.add_argument("--resume", action="store_true", help="continue from OUT/wall_*.onnx.ckpt")
    ap.add_argument("--init", default="",
                    help="start from the weights of this checkpoint ({k} = the fold, 'final' for --final)")
    ap.add_argument("--crop", type=int, default=CROP,
                    help="training crop side, a multiple of 16 (more context: where the wall ends and the street starts)")
    ap.add_argument("--classes", type=int, default=1, choices=(1, N_CLASSES),
                    help=f"1: wall vs the rest (BCE); {N_CLASSES}: wall, ornament, opening, street level, other "
                         "(cross-entropy; the export is still P(wall))")
    ap.add_argument("--context", type=int, default=0,
                    help="dilated residual blocks at the body's deepest level (0: the shipped net's shape)")
    ap.add_argument("--aug", default="full", choices=sorted(AUG),
                    help="training jitter: full (sessions 2-7) or light (halved, session 8)")
    ap.add_argument("--seed", type=int, default=23)
    ap.add_argument("--seed-offset", type=int, default=0,
                    help="added to the seed of the crops and the initial weights only (the folds stay --seed's)")
    ap.add_argument("--final", action="store_true", help="also train wall.onnx on every image")
    ap.add_argument("--only-fold", type=int, default=-1, help="train just this fold's model (-2: none)")
    ap.add_argument("--cache", default=os.path.join(tempfile.gettempdir(), "facadelab_wall_cache"))
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    if args.crop % 16 or args.crop < 64:
        raise SystemExit("--crop must be a multiple of 16, at least 64")
    CROP = args.crop
    AUG_MODE = args.aug
    torch.set_num_threads(args.threads)
    os.makedirs(args.out, exist_ok=True)
    log = sys.stdout
    names = sorted(f[:-4] for f in os.listdir(os.path.join(args.cmp, "base")) if f.endswith(".jpg"))
    items = load_set([os.path.join(args.cmp, "base", n + ".jpg") for n in names],
                     [os.path.join(args.cmp, "base", n + ".png") for n in names], args.cache, "cmp",
                     decode_cmp if args.classes == 1 else decode_cmp_classes)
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
                          [os.path.join(args.paris, "labels", n + ".png") for n in pn], args.cache, "paris",
                          decode_paris if args.classes == 1 else decode_paris_classes)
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
        net, secs = train_one([items[i] for i in sel], [weights[i] for i in sel], args, args.seed + k, log,
                              f"fold {k}", os.path.join(args.out, f"wall_fold{k}.onnx"))
        total += secs
        print(f"fold {k}: trained on {len(sel)} images in {secs:.0f}s", file=log, flush=True)
    if args.final:
        net, secs = train_one(items, weights, args, args.seed + 100, log, "final", os.path.join(args.out, "wall.onnx"))
        total += secs
        print(f"final: trained on {len(items)} images in {secs:.0f}s", file=log, flush=True)
    print(f"total training wall time {total:.0f}s", file=log, flush=True)


if __name__ == "__main__":
    main()
