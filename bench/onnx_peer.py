#!/usr/bin/env python3
"""A real segmentation architecture through `--segmenter MODEL.onnx`:
torchvision's LR-ASPP MobileNetV3-Large (22 classes: background and the 21
ObjectNav categories; seeded random weights, since nothing can be
downloaded here), exported by torch.onnx, run by our tract path
(onnx-segmenter's `onnx_classify` example), by onnxruntime and by PyTorch
on the same seeded frames, each on one thread. Prints the per-pixel
agreement of the classes with PyTorch's and the median milliseconds per
frame of each, with the ratios.

    python3 bench/onnx_peer.py [WIDTH HEIGHT FRAMES]   (default 64 48 20)

Needs torch, torchvision, onnx, onnxscript and onnxruntime (pip)."""

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import onnxruntime
import torch
import torchvision

W, H, N = (int(a) for a in sys.argv[1:4]) if len(sys.argv) > 3 else (64, 48, 20)
torch.set_num_threads(1)
torch.manual_seed(0)
CLASSES = ["background", "chair", "table", "picture", "cabinet", "cushion", "sofa", "bed",
           "chest_of_drawers", "plant", "sink", "toilet", "stool", "towel", "tv_monitor",
           "shower", "bathtub", "counter", "fireplace", "gym_equipment", "seating", "clothes"]
MEAN, STD = [0.485, 0.456, 0.406], [0.229, 0.224, 0.225]


class Out(torch.nn.Module):
    """torchvision's segmenters return a dict; ONNX gets its "out"."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, x):
        return self.net(x)["out"]


net = torchvision.models.segmentation.lraspp_mobilenet_v3_large(
    weights=None, weights_backbone=None, num_classes=len(CLASSES)
)
model = Out(net)
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
with tempfile.TemporaryDirectory() as tmp:
    with open(os.path.join(tmp, "lraspp.json"), "w") as f:
        json.dump({"input": {"width": W, "height": H, "layout": "nchw"},
                   "normalise": {"scale": 255, "mean": MEAN, "std": STD},
                   "classes": CLASSES}, f)
    rng = np.random.RandomState(1)
    # Smooth frames (blocks of colour with noise) rather than white noise.
    blocks = rng.randint(0, 256, (N, H // 8 + 1, W // 8 + 1, 3))
    frames = blocks.repeat(8, axis=1).repeat(8, axis=2)[:, :H, :W]
    frames = np.clip(frames + rng.randint(-20, 21, frames.shape), 0, 255).astype(np.uint8)
    frames_path = os.path.join(tmp, "frames.rgb")
    frames.tofile(frames_path)
    inputs = ((frames / 255.0 - MEAN) / STD).transpose(0, 3, 1, 2).astype(np.float32)
    # Random weights with batch norm's default statistics give one class
    # everywhere, which any runtime would match. Batch norm calibrated on
    # the frames (a real network's statistics are its data's) and the
    # heads' biases zeroed give many classes, so agreement means something.
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.momentum = None
    with torch.no_grad():
        model.train()
        model(torch.from_numpy(inputs))
        for head in (net.classifier.low_classifier, net.classifier.high_classifier):
            head.bias.zero_()
    model.eval()
    onnx_path = os.path.join(tmp, "lraspp.onnx")
    x0 = torch.zeros(1, 3, H, W)
    torch.onnx.export(model, (x0,), onnx_path, input_names=["rgb"], output_names=["out"],
                      opset_version=17, dynamo=False)

    def timed(run):
        classes, ms = [], []
        for x in inputs:
            t = time.perf_counter()
            out = run(x[None])
            ms.append((time.perf_counter() - t) * 1e3)
            classes.append(out[0].argmax(axis=0))
        return np.array(classes), statistics.median(ms)

    with torch.no_grad():
        ref, torch_ms = timed(lambda x: model(torch.from_numpy(x)).numpy())
    opts = onnxruntime.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    sess = onnxruntime.InferenceSession(onnx_path, opts, providers=["CPUExecutionProvider"])
    ort, ort_ms = timed(lambda x: sess.run(None, {"rgb": x})[0])
    subprocess.run(["cargo", "build", "--quiet", "--release", "-p", "onnx-segmenter",
                    "--example", "onnx_classify"], cwd=root, check=True)
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(root, "target"))
    classes_path = os.path.join(tmp, "classes.u8")
    ours_ms = float(subprocess.run(
        [os.path.join(target, "release", "examples", "onnx_classify"), onnx_path, frames_path,
         classes_path], check=True, capture_output=True, text=True).stdout)
    ours = np.fromfile(classes_path, dtype=np.uint8).reshape(N, H, W)

print(f"LR-ASPP MobileNetV3-Large, {len(CLASSES)} classes, {W} x {H}, {N} frames, 1 thread each")
counts = np.bincount(ref.reshape(-1), minlength=len(CLASSES))
print(f"PyTorch's classes: {np.count_nonzero(counts)} distinct, the most common on {counts.max() / ref.size:.3f} of pixels")
print(f"class agreement with PyTorch: tract {np.mean(ours == ref):.5f}, onnxruntime {np.mean(ort == ref):.5f}")
print(f"ms per frame (median): tract {ours_ms:.2f}, onnxruntime {ort_ms:.2f}, PyTorch {torch_ms:.2f}")
print(f"ratio tract / onnxruntime {ours_ms / ort_ms:.2f}, tract / PyTorch {ours_ms / torch_ms:.2f}")
