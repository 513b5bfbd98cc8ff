#!/usr/bin/env python3
"""Train the learned window evidence (a small U-Net) on the CMP facade base set.

Offline, dev-time only: nothing at run time needs Python. The net predicts, per pixel, whether
the pixel lies inside a window box shrunk to 60 % of its size around its centre; the engine
(engine/lattice/window_evidence.cpp) thresholds that heatmap, grows each connected component
back by 1/0.6 and uses the heatmap as the per-node window unary of the lattice MRF (§5.3).

Images are scaled so the long side is LONG_SIDE px before training and before inference, so the
working scale follows the image, not its pixel count.

k-fold BY IMAGE: the images are split into K folds with a seeded permutation, written to
OUT/windows_folds.csv (image,fold). Model windows_foldK.onnx is trained on every fold but K;
`facadelab-cli eval lattice --folds K` scores each image only with the model that never saw it.

Exact command of the shipped models (see resources/models/README.md; Debian's python3). First
the 1-channel models of the previous session (BatchNorm, 650-step schedule stopped at 500):
  /usr/bin/python3 scripts/train_windows.py --data ../shared/data/cmp_facade_base \
      --out INIT --folds 2 --steps 650 --stop-at 500 --seed 17 --threads 1
(that version's 1-channel head: the files are in git, `git show 27d6b08:resources/models/
windows_fold0.onnx > INIT/windows_fold0.onnx`, the same for fold 1); then the shipped 3-channel
models, fine-tuned from
them (--init: each fold from its own fold model, so no held-out image leaks; --final from
INIT/windows_fold1.onnx), one after the other:
  for f in 0 1; do /usr/bin/python3 scripts/train_windows.py --data ../shared/data/cmp_facade_base \
      --out resources/models --folds 2 --steps 300 --stop-at 200 --seed 17 --threads 1 \
      --only-fold $f --init INIT --lr 5e-4; done
  /usr/bin/python3 scripts/train_windows.py ... (the same) --only-final --init INIT --lr 5e-4
--only-final writes windows.onnx (all images). Third pass (the shipped fold models now): each
fold fine-tuned again from its own second-pass model, a full 600-step schedule:
  for f in 0 1; do /usr/bin/python3 scripts/train_windows.py --data ../shared/data/cmp_facade_base \
      --out resources/models --folds 2 --steps 600 --seed 17 --threads 1 --only-fold $f \
      --init SECOND_PASS --lr 5e-4 --extent-weight 1.5; done
and windows.onnx is a copy of that third-pass windows_fold1.onnx (resources/models/README.md).
Fourth pass (the shipped fold models now): each fold again from its own third-pass model, 450
steps at LR 4e-4 (the same for a model on all 328 from the third-pass fold 1, --only-final,
not shipped: see the README):
  for f in 0 1; do /usr/bin/python3 scripts/train_windows.py --data ../shared/data/cmp_facade_base \
      --out OUT --folds 2 --steps 450 --seed 17 --threads 1 --only-fold $f \
      --init THIRD_PASS --lr 4e-4 --extent-weight 1.5; done
Fifth pass (h5/windows): each fold again from its own fourth-pass model, 450 steps at LR 4e-4 on
new crops (--seed-offset 1000: the fold split still follows --seed 17); only fold 1's result is
shipped (fold 0's was worse on its held-out fold, resources/models/README.md):
  for f in 0 1; do /usr/bin/python3 scripts/train_windows.py --data ../shared/data/cmp_facade_base \
      --out OUT --folds 2 --steps 450 --seed 17 --seed-offset 1000 --threads 1 --only-fold $f \
      --init FOURTH_PASS --lr 4e-4 --extent-weight 1.5; done
Sixth pass (h7/windows): each fold again from its shipped model, 450 steps at LR 2e-4 on new crops
(--seed-offset 2000); only fold 1's result is shipped (resources/models/README.md):
  for f in 0 1; do /usr/bin/python3 scripts/train_windows.py --data ../shared/data/cmp_facade_base \
      --out OUT --folds 2 --steps 450 --seed 17 --seed-offset 2000 --threads 1 --only-fold $f \
      --init SHIPPED --lr 2e-4 --extent-weight 1.5; done
Session 8 (h8/windows): more context and the missed windows, without starting from scratch.
--context 3 adds three residual blocks of dilated 3x3 convolutions (dilation 1, 2, 4; 72
channels) after the deepest level, their second convolution zero-initialised, so the warm start
IS the shipped model (checked: max output difference 0); --mine 0.3 centres 30 % of the crops on
the training windows the warm-start model misses (mean heat in the shrunk box < 0.4, found by a
forward pass over the fold's TRAINING images only: 917 of 5,370 for fold 0); --crop 192. Each
fold from its own shipped model:
  for f in 0 1; do /usr/bin/python3 scripts/train_windows.py --data ../shared/data/cmp_facade_base \
      --out OUT --folds 2 --steps 450 --seed 17 --seed-offset 3000 --threads 1 --only-fold $f \
      --init SHIPPED --lr 2e-4 --extent-weight 1.5 --context 3 --context-lr 10 --mine 0.3 --crop 192; done
(the shipped files and any second pass: resources/models/README.md, "session 8, h8/windows").
"""
import argparse
import csv
import os
import random
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

SHRINK = 0.6  # the target box is the window box shrunk to 60 % around its centre
LONG_SIDE = 512
CROP = 176
MEAN, SCALE = 127.5, 1.0 / 64.0  # input normalisation, the same as blobFromImage in the engine
EXTENT_WEIGHT = 0.5
EXTENT_UNIT = 16.0  # px at the work scale; the extent channels are log(size / EXTENT_UNIT)


def block(cin, cout, bn=True):
    # bn=False: convs with bias and no BatchNorm, the shape of an exported (BN-fused) model, so
    # a shipped ONNX can be fine-tuned (--init) as exactly the function it computes
    norm = (lambda c: nn.BatchNorm2d(c)) if bn else (lambda c: nn.Identity())
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1, bias=not bn), norm(cout), nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1, bias=not bn), norm(cout), nn.ReLU(inplace=True))


class ContextBlock(nn.Module):
    """A residual block of two dilated 3x3 convolutions at the deepest level (1/8 of the working
    scale): a pixel there sees the neighbouring windows of its row and column, the repetition that
    tells a glass pane or a dark sash from a shop sign (§5.3's regularity, learned). The second
    convolution starts at zero weight and bias, so a net warm-started from a model without these
    blocks computes exactly that model's function at step 0 (x >= 0 after the level's ReLU)."""

    def __init__(self, c, dilation):
        super().__init__()
        self.a = nn.Conv2d(c, c, 3, padding=dilation, dilation=dilation)
        self.b = nn.Conv2d(c, c, 3, padding=dilation, dilation=dilation)
        nn.init.zeros_(self.b.weight)
        nn.init.zeros_(self.b.bias)

    def forward(self, x):
        return F.relu(x + self.b(F.relu(self.a(x))))


CONTEXT_DILATIONS = (1, 2, 4, 8)


class UNet(nn.Module):
    """4 levels (12-24-48-72 channels: sized for 2 shared CPU cores), two 3x3 conv + BN + ReLU per level, bilinear upsampling.
    context > 0: that many ContextBlocks (dilations 1, 2, 4, 8) after the deepest level."""

    def __init__(self, ch=(12, 24, 48, 72), bn=True, context=0):
        super().__init__()
        self.enc = nn.ModuleList()
        cin = 3
        for c in ch:
            self.enc.append(block(cin, c, bn))
            cin = c
        self.ctx = nn.Sequential(*[ContextBlock(ch[-1], CONTEXT_DILATIONS[i % len(CONTEXT_DILATIONS)])
                                   for i in range(context)])
        self.pool = nn.MaxPool2d(2)
        self.up = nn.Upsample(scale_factor=2, mode="bilinear", align_corners=False)
        self.dec = nn.ModuleList()
        for i in range(len(ch) - 1, 0, -1):
            self.dec.append(block(ch[i] + ch[i - 1], ch[i - 1], bn))
        # channel 0: window heat (logit); 1, 2: log(box width / EXTENT_UNIT), log(box height /
        # EXTENT_UNIT) of the whole window box, regressed only inside the shrunk box
        self.head = nn.Conv2d(ch[0], 3, 1)
        self.export_sigmoid = False

    def forward(self, x):
        skips = []
        for i, e in enumerate(self.enc):
            x = e(x)
            if i < len(self.enc) - 1:
                skips.append(x)
                x = self.pool(x)
        x = self.ctx(x)
        for d in self.dec:
            x = d(torch.cat([self.up(x), skips.pop()], 1))
        x = self.head(x)
        if self.export_sigmoid:
            return torch.cat([torch.sigmoid(x[:, :1]), x[:, 1:]], 1)
        return x


def read_raw(path):
    with open(path, "rb") as f:
        header = f.readline().split()
        rows, cols, orig_rows, orig_cols = (int(v) for v in header)
        img = np.frombuffer(f.read(rows * cols * 3), dtype=np.uint8).reshape(rows, cols, 3)
    return img, orig_rows, orig_cols


def run_prep(paths, long_side, cache, out_dir, nearest=False):
    """Decode and scale images with the C++ helper (no image decoder in Debian's torch) into
    out_dir/<stem>.raw, skipping those already there; nearest=True for label maps."""
    os.makedirs(out_dir, exist_ok=True)
    stem = lambda p: os.path.splitext(os.path.basename(p))[0]
    todo = [p for p in paths if not os.path.exists(os.path.join(out_dir, stem(p) + ".raw"))]
    if not todo:
        return
    os.makedirs(cache, exist_ok=True)
    exe = os.path.join(cache, "windows_prep")
    if not os.path.exists(exe):
        src = os.path.join(os.path.dirname(os.path.abspath(__file__)), "windows_prep.cpp")
        flags = subprocess.check_output(["pkg-config", "--cflags", "--libs", "opencv4"], text=True).split()
        subprocess.check_call(["c++", "-O1", "-o", exe, src] + flags)
    for i in range(0, len(todo), 50):
        subprocess.check_call([exe] + (["--nearest"] if nearest else []) + [str(long_side), out_dir] + todo[i:i + 50])


def prep_images(data, names, cache):
    run_prep([os.path.join(data, "base", n + ".jpg") for n in names], LONG_SIDE, cache, cache)


def load_dataset(data, cache):
    boxes = {}
    with open(os.path.join(data, "objects_px.csv")) as f:
        for row in csv.DictReader(f):
            boxes.setdefault(row["image"], [])
            if row["label_name"] == "window":
                boxes[row["image"]].append(tuple(float(row[k]) for k in ("x_min", "y_min", "x_max", "y_max")))
    names = sorted(boxes)
    prep_images(data, names, cache)
    items = []
    for n in names:
        img, orows, ocols = read_raw(os.path.join(cache, n + ".raw"))
        rows, cols = img.shape[:2]
        sx, sy = cols / ocols, rows / orows
        target = np.zeros((3, rows, cols), dtype=np.float32)
        scaled = [(x0 * sx, y0 * sy, x1 * sx, y1 * sy) for (x0, y0, x1, y1) in boxes[n]]
        # larger boxes first, so where shrunk boxes overlap the smaller window's extent wins
        for (x0, y0, x1, y1) in sorted(boxes[n], key=lambda b: -(b[2] - b[0]) * (b[3] - b[1])):
            cx, cy, hw, hh = (x0 + x1) / 2 * sx, (y0 + y1) / 2 * sy, (x1 - x0) / 2 * sx * SHRINK, (y1 - y0) / 2 * sy * SHRINK
            a, b = int(round(cx - hw)), int(round(cx + hw))
            c, d = int(round(cy - hh)), int(round(cy + hh))
            sl = (slice(max(c, 0), max(d, c + 1)), slice(max(a, 0), max(b, a + 1)))
            target[0][sl] = 1.0
            target[1][sl] = np.log(max((x1 - x0) * sx, 1.0) / EXTENT_UNIT)
            target[2][sl] = np.log(max((y1 - y0) * sy, 1.0) / EXTENT_UNIT)
        # pad small images to the crop size (replicated border, no window there)
        pr, pc = max(0, CROP - rows), max(0, CROP - cols)
        if pr or pc:
            img = np.pad(img, ((0, pr), (0, pc), (0, 0)), mode="edge")
            target = np.pad(target, ((0, 0), (0, pr), (0, pc)))
        items.append((n, torch.from_numpy(np.ascontiguousarray(img.transpose(2, 0, 1))).float(),
                      torch.from_numpy(target), scaled))
    return items


def mine_hard(net, items, log, tag, thresh=0.4):
    """Hard windows of the TRAINING images (the caller passes only its fold's training split): the
    boxes where the warm-start model's mean heat inside the shrunk box is below thresh, i.e. the
    windows the engine's components (heat 0.4) miss. Returns {item index: [box, ...]}."""
    net.eval()
    hard, n_all, n_hard = {}, 0, 0
    t0 = time.time()
    with torch.no_grad():
        for i, it in enumerate(items):
            img = it[1]
            rows, cols = img.shape[1], img.shape[2]
            pr, pc = (-rows) % 16, (-cols) % 16
            x = F.pad((img[None] - MEAN) * SCALE, (0, pc, 0, pr), mode="replicate")
            heat = torch.sigmoid(net(x)[0, 0, :rows, :cols]).numpy()
            for (x0, y0, x1, y1) in it[3]:
                cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
                hw, hh = max((x1 - x0) / 2 * SHRINK, 0.5), max((y1 - y0) / 2 * SHRINK, 0.5)
                a, b = max(int(round(cx - hw)), 0), min(max(int(round(cx + hw)), int(round(cx - hw)) + 1), cols)
                c, d = max(int(round(cy - hh)), 0), min(max(int(round(cy + hh)), int(round(cy - hh)) + 1), rows)
                if b <= a or d <= c:
                    continue
                n_all += 1
                if float(heat[c:d, a:b].mean()) < thresh:
                    hard.setdefault(i, []).append((x0, y0, x1, y1))
                    n_hard += 1
    net.train()
    print(f"[{tag}] mined {n_hard} of {n_all} training windows with heat < {thresh} on {len(hard)} of "
          f"{len(items)} images ({time.time() - t0:.0f}s)", file=log, flush=True)
    return hard


def sample_batch(items, rng, batch, hard=None, mine_frac=0.0):
    xs, ys = [], []
    hard_keys = sorted(hard) if hard else []
    for _ in range(batch):
        box = None
        if hard_keys and rng.random() < mine_frac:
            # an image with missed windows first (uniform over images, so a few photos with
            # hundreds of small panes do not take every mined crop), then one of its windows
            k = hard_keys[rng.randrange(len(hard_keys))]
            _, img, tgt = items[k][:3]
            box = hard[k][rng.randrange(len(hard[k]))]
        else:
            _, img, tgt = items[rng.randrange(len(items))][:3]
        s = rng.uniform(0.8, 1.25)  # scale jitter: the engine's long-side normalisation is not exact
        size = min(int(CROP * s), img.shape[1], img.shape[2])
        if box is None:
            r = rng.randrange(img.shape[1] - size + 1)
            c = rng.randrange(img.shape[2] - size + 1)
        else:  # the window's centre anywhere in the crop's middle 60 %
            cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
            r = int(cy - size * rng.uniform(0.2, 0.8))
            c = int(cx - size * rng.uniform(0.2, 0.8))
            r = min(max(r, 0), img.shape[1] - size)
            c = min(max(c, 0), img.shape[2] - size)
        x = img[:, r:r + size, c:c + size].unsqueeze(0)
        y = tgt[:, r:r + size, c:c + size][None]
        if size != CROP:
            x = F.interpolate(x, size=(CROP, CROP), mode="bilinear", align_corners=False)
            y = F.interpolate(y, size=(CROP, CROP), mode="nearest")
            y[:, 1:] += float(np.log(CROP / size))  # the window grew by CROP / size
        if rng.random() < 0.5:
            x, y = x.flip(3), y.flip(3)
        gain, bias = rng.uniform(0.7, 1.3), rng.uniform(-30, 30)
        x = (x * gain + bias).clamp(0, 255)
        xs.append(x)
        ys.append(y)
    x = (torch.cat(xs) - MEAN) * SCALE
    return x, torch.cat(ys)


def load_onnx_init(net, path):
    """Copy the (BN-fused) conv weights of an exported model into a bn=False UNet, in graph order.
    A 1-channel model's head initialises the heat channel; the extent channels keep their init."""
    import onnx
    from onnx import numpy_helper
    m = onnx.load(path)
    init = {i.name: numpy_helper.to_array(i) for i in m.graph.initializer}
    convs = [n for n in m.graph.node if n.op_type == "Conv"]
    conv_of = lambda part: [mod for mod in part.modules() if isinstance(mod, nn.Conv2d)]
    base = conv_of(net.enc) + conv_of(net.dec) + conv_of(net.head)
    mods = conv_of(net.enc) + conv_of(net.ctx) + conv_of(net.dec) + conv_of(net.head)  # graph order
    if len(convs) != len(mods):
        if len(convs) != len(base):
            raise SystemExit(f"{path}: {len(convs)} convolutions, the net has {len(mods)}")
        mods = base  # a model without context blocks: they keep their zero-output init
    for node, mod in zip(convs, mods):
        w = torch.from_numpy(init[node.input[1]].copy())
        b = torch.from_numpy(init[node.input[2]].copy())
        with torch.no_grad():
            mod.weight[:w.shape[0]] = w
            mod.bias[:b.shape[0]] = b


def train_one(items, steps, seed, log, tag, checkpoint=None, stop_at=0, init=None, lr=2e-3,
              extent_weight=EXTENT_WEIGHT, context=0, context_lr=10.0, mine_frac=0.0, mine_heat=0.4):
    torch.manual_seed(seed)
    rng = random.Random(seed)
    net = UNet(bn=init is None, context=context)
    if init:
        load_onnx_init(net, init)
        print(f"[{tag}] initialised from {init}", file=log, flush=True)
    hard = mine_hard(net, items, log, tag, mine_heat) if mine_frac > 0 else None
    # the new context blocks start from zero and learn at context_lr x the warm-started body's LR
    ctx_ids = {id(p) for p in net.ctx.parameters()}
    groups = [{"params": [p for p in net.parameters() if id(p) not in ctx_ids]}]
    lrs = [lr]
    if ctx_ids:
        groups.append({"params": list(net.ctx.parameters())})
        lrs.append(lr * context_lr)
    opt = torch.optim.Adam(groups, lr=lr)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lrs, total_steps=steps, pct_start=0.1)
    net.train()
    t0 = time.time()
    avg = None
    last = stop_at if 0 < stop_at < steps else steps
    for step in range(1, last + 1):
        x, y = sample_batch(items, rng, 8, hard, mine_frac)
        out = net(x)
        mask = y[:, :1]
        loss = F.binary_cross_entropy_with_logits(out[:, :1], mask)
        # extent: smooth L1 on log size inside the shrunk boxes (elsewhere undefined)
        ext = F.smooth_l1_loss(out[:, 1:], y[:, 1:], reduction="none") * mask
        loss = loss + extent_weight * ext.sum() / (2 * mask.sum() + 1.0)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        avg = loss.item() if avg is None else 0.98 * avg + 0.02 * loss.item()
        if step % 50 == 0 or step == last:
            print(f"[{tag}] step {step}/{steps} loss {avg:.4f} {time.time() - t0:.0f}s", file=log, flush=True)
        if checkpoint and step % 100 == 0 and step < last:
            export(net, checkpoint)  # a usable model if the run has to be stopped early
            net.train()
    return net, time.time() - t0


def export(net, path):
    net.eval()  # BatchNorm in eval mode: running statistics, as OpenCV dnn expects
    net.export_sigmoid = True
    dummy = torch.zeros(1, 3, 256, 256)
    torch.onnx.export(net, dummy, path, opset_version=11, input_names=["image"], output_names=["heat"],
                      dynamic_axes={"image": {2: "h", 3: "w"}, "heat": {2: "h", 3: "w"}})
    net.export_sigmoid = False
    inline_identity_initializers(path)


def inline_identity_initializers(path):
    """torch's exporter shares equal weight tensors (the context blocks' zero-initialised convs)
    through Identity nodes on one initializer; OpenCV 4.6's importer cannot read an Identity of a
    constant, so each such output becomes an initializer of its own."""
    import onnx
    from onnx import numpy_helper
    m = onnx.load(path)
    init = {i.name: i for i in m.graph.initializer}
    keep, changed = [], False
    for node in m.graph.node:
        if node.op_type == "Identity" and node.input[0] in init:
            arr = numpy_helper.to_array(init[node.input[0]])
            m.graph.initializer.append(numpy_helper.from_array(arr.copy(), node.output[0]))
            changed = True
        else:
            keep.append(node)
    if changed:
        del m.graph.node[:]
        m.graph.node.extend(keep)
        onnx.save(m, path)


def main():
    global CROP
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True, help="cmp_facade_base folder (objects_px.csv, base/)")
    ap.add_argument("--out", default="resources/models")
    ap.add_argument("--folds", type=int, default=2)
    ap.add_argument("--steps", type=int, default=650, help="training steps per model (batch 8): the LR schedule")
    ap.add_argument("--stop-at", type=int, default=0,
                    help="stop after this many steps of the --steps schedule (0 = run it all)")
    ap.add_argument("--seed", type=int, default=17)
    ap.add_argument("--final", action="store_true", help="also train one model on all images")
    ap.add_argument("--only-fold", type=int, default=-1, help="train just this fold's model")
    ap.add_argument("--only-final", action="store_true", help="train just the model on all images")
    ap.add_argument("--cache", default=os.path.join(tempfile.gettempdir(), "facadelab_windows_cache"))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--init", default="",
                    help="fine-tune from exported models: a folder with windows_fold<k>.onnx (each fold from its "
                         "own, so no held-out image leaks) and windows.onnx or windows_fold1.onnx for --final")
    ap.add_argument("--lr", type=float, default=2e-3, help="max LR of the one-cycle schedule")
    ap.add_argument("--seed-offset", type=int, default=0,
                    help="added to the training seed only (new crops and data order; the fold split keeps --seed)")
    ap.add_argument("--extent-weight", type=float, default=EXTENT_WEIGHT,
                    help="weight of the extent (log box size) loss against the heat BCE")
    ap.add_argument("--context", type=int, default=0,
                    help="residual dilated context blocks after the deepest level (zero-initialised: a warm "
                         "start from a model without them is that model at step 0)")
    ap.add_argument("--context-lr", type=float, default=10.0, help="LR factor of the context blocks")
    ap.add_argument("--mine", type=float, default=0.0,
                    help="fraction of crops centred on training windows the warm-start model misses "
                         "(mean heat in the shrunk box < --mine-heat); mined on the fold's training images only")
    ap.add_argument("--mine-heat", type=float, default=0.4)
    ap.add_argument("--crop", type=int, default=CROP, help="training crop side (px at the work scale)")
    args = ap.parse_args()
    CROP = args.crop
    torch.set_num_threads(args.threads)  # Debian's torch starts with 1 thread
    os.makedirs(args.out, exist_ok=True)
    log = sys.stdout
    items = load_dataset(args.data, args.cache)
    names = [it[0] for it in items]
    order = list(range(len(names)))
    random.Random(args.seed).shuffle(order)
    fold_of = {names[i]: k % args.folds for k, i in enumerate(order)}
    with open(os.path.join(args.out, "windows_folds.csv"), "w") as f:
        f.write("image,fold\n")
        for n in names:
            f.write(f"{n},{fold_of[n]}\n")
    print(f"{len(items)} images, {args.folds} folds by image (seed {args.seed})", file=log, flush=True)
    total = 0.0
    for k in range(args.folds):
        if (args.only_fold >= 0 and k != args.only_fold) or args.only_final:
            continue
        train = [it for it in items if fold_of[it[0]] != k]
        path = os.path.join(args.out, f"windows_fold{k}.onnx")
        init = os.path.join(args.init, f"windows_fold{k}.onnx") if args.init else None
        net, secs = train_one(train, args.steps, args.seed + args.seed_offset + k, log, f"fold {k}", path + ".partial", args.stop_at,
                              init, args.lr, args.extent_weight, args.context, args.context_lr, args.mine,
                              args.mine_heat)
        total += secs
        export(net, path)
        print(f"fold {k}: trained on {len(train)} images in {secs:.0f}s", file=log, flush=True)
    if args.final or args.only_final:
        init = os.path.join(args.init, "windows_final_init.onnx") if args.init else None
        if init and not os.path.exists(init):
            init = os.path.join(args.init, f"windows_fold{args.folds - 1}.onnx")
        net, secs = train_one(items, args.steps, args.seed + args.seed_offset + 100, log, "final",
                              os.path.join(args.out, "windows.onnx.partial"), args.stop_at, init, args.lr,
                              args.extent_weight, args.context, args.context_lr, args.mine, args.mine_heat)
        total += secs
        export(net, os.path.join(args.out, "windows.onnx"))
    print(f"total training wall time {total:.0f}s", file=log, flush=True)


if __name__ == "__main__":
    main()
