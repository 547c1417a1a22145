"""The tiny ONNX segmenters of onnx-segmenter's tests, made with the `onnx`
package (pinned in .ci/run, which regenerates them and compares the bytes
with the committed fixtures), and the class maps that numpy computes for
them on a seeded 16 x 12 test frame: the expected outputs.

    python3 onnx-segmenter/tests/make_models.py onnx-segmenter/tests/fixtures
"""

import json
import os
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

W, H = 16, 12
IR_VERSION, OPSET = 8, 13


def save(model, path):
    onnx.checker.check_model(model, full_check=True)
    with open(path, "wb") as f:
        f.write(model.SerializeToString())


def write_json(path, value, **dump_args):
    with open(path, "w") as f:
        json.dump(value, f, **dump_args)
        f.write("\n")


def tensor(name, array):
    return numpy_helper.from_array(np.asarray(array, dtype=np.float32), name)


def model(nodes, inputs, outputs, inits, name):
    graph = helper.make_graph(nodes, name, inputs, outputs, initializer=inits)
    return helper.make_model(
        graph, ir_version=IR_VERSION, opset_imports=[helper.make_opsetid("", OPSET)]
    )


def conv2d(x, w, b, pad):
    """NCHW convolution, stride 1, in float64: the reference."""
    n, c, h, wd = x.shape
    k = w.shape[2]
    xp = np.pad(x, ((0, 0), (0, 0), (pad, pad), (pad, pad)))
    out = np.zeros((n, w.shape[0], h, wd))
    for dj in range(k):
        for di in range(k):
            patch = xp[:, :, dj : dj + h, di : di + wd]
            out += np.einsum("nchw,oc->nohw", patch, w[:, :, dj, di])
    return out + b[None, :, None, None]


def main(out):
    os.makedirs(out, exist_ok=True)
    rng = np.random.RandomState(0)
    mean = np.array([0.485, 0.456, 0.406])
    std = np.array([0.229, 0.224, 0.225])

    # tiny_nchw: 3x3 convolution (padded) -> ReLU -> 1x1 convolution, three
    # classes, ImageNet normalisation, symbolic height and width.
    w1 = rng.normal(0, 0.5, (4, 3, 3, 3)).astype(np.float32)
    b1 = rng.normal(0, 0.1, 4).astype(np.float32)
    w2 = rng.normal(0, 0.5, (3, 4, 1, 1)).astype(np.float32)
    b2 = rng.normal(0, 0.1, 3).astype(np.float32)
    tiny = model(
        [
            helper.make_node("Conv", ["rgb", "w1", "b1"], ["h1"], pads=[1, 1, 1, 1]),
            helper.make_node("Relu", ["h1"], ["a1"]),
            helper.make_node("Conv", ["a1", "w2", "b2"], ["logits"]),
        ],
        [helper.make_tensor_value_info("rgb", TensorProto.FLOAT, [1, 3, "height", "width"])],
        [helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, 3, "height", "width"])],
        [tensor("w1", w1), tensor("b1", b1), tensor("w2", w2), tensor("b2", b2)],
        "tiny_nchw",
    )
    save(tiny, os.path.join(out, "tiny_nchw.onnx"))
    spec = {
        "input": {"width": W, "height": H, "layout": "nchw"},
        "normalise": {"scale": 255.0, "mean": mean.tolist(), "std": std.tolist()},
        "classes": ["background", "bed", "chair"],
    }
    write_json(os.path.join(out, "tiny_nchw.json"), spec, indent=2)

    # The test frame: seeded colours, one row pure green.
    frame = rng.randint(0, 256, (H, W, 3))
    frame[H // 2, :, :] = [0, 255, 0]
    x = ((frame / 255.0 - mean) / std).transpose(2, 0, 1)[None]
    h = np.maximum(conv2d(x, w1.astype(np.float64), b1.astype(np.float64), 1), 0)
    logits = conv2d(h, w2.astype(np.float64), b2.astype(np.float64), 0)[0]
    top = np.sort(logits, axis=0)
    # float32 inference agrees with this float64 reference on every pixel
    # only if no pixel is a near tie.
    assert (top[-1] - top[-2]).min() > 1e-3, (top[-1] - top[-2]).min()
    tiny_classes = logits.argmax(axis=0)

    # green_bed_nhwc: an NHWC input transposed in the graph, a 1x1
    # convolution scoring 2g - r - b - 1.5 for the bed against 0 for the
    # background (so pure green [0, 255, 0] and nothing of the box room's
    # other colours is a bed), and the graph's own ArgMax: int64 classes.
    wg = np.array([[0, 0, 0], [-1, 2, -1]], dtype=np.float32).reshape(2, 3, 1, 1)
    bg = np.array([0, -1.5], dtype=np.float32)
    green = model(
        [
            helper.make_node("Transpose", ["rgb"], ["nchw"], perm=[0, 3, 1, 2]),
            helper.make_node("Conv", ["nchw", "wg", "bg"], ["scores"]),
            helper.make_node("ArgMax", ["scores"], ["classes"], axis=1, keepdims=0),
        ],
        [helper.make_tensor_value_info("rgb", TensorProto.FLOAT, [1, "height", "width", 3])],
        [helper.make_tensor_value_info("classes", TensorProto.INT64, [1, "height", "width"])],
        [tensor("wg", wg), tensor("bg", bg)],
        "green_bed_nhwc",
    )
    save(green, os.path.join(out, "green_bed_nhwc.onnx"))
    spec = {
        "input": {"width": W, "height": H, "layout": "nhwc"},
        "normalise": {"scale": 255.0, "mean": [0, 0, 0], "std": [1, 1, 1]},
        "classes": ["background", "bed"],
    }
    write_json(os.path.join(out, "green_bed_nhwc.json"), spec, indent=2)
    f = frame / 255.0
    green_classes = (2 * f[..., 1] - f[..., 0] - f[..., 2] - 1.5 > 0).astype(int)

    # fixed_8x8: the tiny network with a fixed 1 x 3 x 8 x 8 input, which a
    # 16 x 12 JSON contradicts.
    fixed = onnx.ModelProto()
    fixed.CopyFrom(tiny)
    fixed.graph.name = "fixed_8x8"
    for v in list(fixed.graph.input) + list(fixed.graph.output):
        dims = v.type.tensor_type.shape.dim
        dims[2].Clear()
        dims[2].dim_value = 8
        dims[3].Clear()
        dims[3].dim_value = 8
    save(fixed, os.path.join(out, "fixed_8x8.onnx"))

    # unet_like: the operators of a real exported segmenter (batch norm,
    # max pooling, nearest upsampling, a skip concatenation, softmax) with
    # scores at half the input's resolution: each input pixel reads the
    # output pixel nearest its centre.
    def init(shape, scale=0.5):
        return rng.normal(0, scale, shape).astype(np.float32)

    u_w1, u_b1 = init((6, 3, 3, 3)), init(6, 0.1)
    bn_scale, bn_bias = (1 + init(6, 0.1)), init(6, 0.1)
    bn_mean, bn_var = init(6, 0.1), (0.5 + np.abs(init(6, 0.2)))
    u_w2, u_b2 = init((6, 6, 3, 3)), init(6, 0.1)
    u_w3, u_b3 = init((4, 12, 1, 1)), init(4, 0.1)
    unet = model(
        [
            helper.make_node("Conv", ["rgb", "w1", "b1"], ["c1"], pads=[1, 1, 1, 1]),
            helper.make_node(
                "BatchNormalization", ["c1", "bn_s", "bn_b", "bn_m", "bn_v"], ["n1"], epsilon=1e-5
            ),
            helper.make_node("Relu", ["n1"], ["a1"]),
            helper.make_node("MaxPool", ["a1"], ["p1"], kernel_shape=[2, 2], strides=[2, 2]),
            helper.make_node("Conv", ["p1", "w2", "b2"], ["c2"], pads=[1, 1, 1, 1]),
            helper.make_node("Relu", ["c2"], ["a2"]),
            helper.make_node(
                "Resize",
                ["a2", "", "scales"],
                ["up"],
                mode="nearest",
                coordinate_transformation_mode="asymmetric",
                nearest_mode="floor",
            ),
            helper.make_node("Concat", ["a1", "up"], ["cat"], axis=1),
            helper.make_node("Conv", ["cat", "w3", "b3"], ["full"]),
            helper.make_node("AveragePool", ["full"], ["half"], kernel_shape=[2, 2], strides=[2, 2]),
            helper.make_node("Softmax", ["half"], ["probs"], axis=1),
        ],
        [helper.make_tensor_value_info("rgb", TensorProto.FLOAT, [1, 3, "height", "width"])],
        [helper.make_tensor_value_info("probs", TensorProto.FLOAT, [1, 4, None, None])],
        [
            tensor("w1", u_w1), tensor("b1", u_b1),
            tensor("bn_s", bn_scale), tensor("bn_b", bn_bias),
            tensor("bn_m", bn_mean), tensor("bn_v", bn_var),
            tensor("w2", u_w2), tensor("b2", u_b2),
            tensor("w3", u_w3), tensor("b3", u_b3),
            tensor("scales", [1, 1, 2, 2]),
        ],
        "unet_like",
    )
    save(unet, os.path.join(out, "unet_like.onnx"))
    spec = {
        "input": {"width": W, "height": H},
        "normalise": {"scale": 255.0, "mean": mean.tolist(), "std": std.tolist()},
        "classes": ["background", "bed", "chair", "sofa"],
    }
    write_json(os.path.join(out, "unet_like.json"), spec, indent=2)
    f64 = lambda a: a.astype(np.float64)
    c1 = conv2d(x, f64(u_w1), f64(u_b1), 1)
    n1 = (c1 - f64(bn_mean)[None, :, None, None]) / np.sqrt(
        f64(bn_var)[None, :, None, None] + 1e-5
    ) * f64(bn_scale)[None, :, None, None] + f64(bn_bias)[None, :, None, None]
    a1 = np.maximum(n1, 0)
    p1 = a1.reshape(1, 6, H // 2, 2, W // 2, 2).max(axis=(3, 5))
    a2 = np.maximum(conv2d(p1, f64(u_w2), f64(u_b2), 1), 0)
    up = a2.repeat(2, axis=2).repeat(2, axis=3)
    full = conv2d(np.concatenate([a1, up], axis=1), f64(u_w3), f64(u_b3), 0)
    half = full.reshape(1, 4, H // 2, 2, W // 2, 2).mean(axis=(3, 5))[0]
    e = np.exp(half - half.max(axis=0))
    probs = e / e.sum(axis=0)
    top = np.sort(probs, axis=0)
    assert (top[-1] - top[-2]).min() > 1e-4, (top[-1] - top[-2]).min()
    half_classes = probs.argmax(axis=0)
    # The output pixel nearest input pixel (j, i)'s centre.
    near = lambda k, n_src, n_out: min((2 * k + 1) * n_src // (2 * n_out), n_src - 1)
    unet_classes = np.array(
        [[half_classes[near(j, H // 2, H), near(i, W // 2, W)] for i in range(W)] for j in range(H)]
    )

    expected = {
        "width": W,
        "height": H,
        "rgb": frame.reshape(-1, 3).tolist(),
        "tiny_nchw": tiny_classes.reshape(-1).tolist(),
        "green_bed_nhwc": green_classes.reshape(-1).tolist(),
        "unet_like": unet_classes.reshape(-1).tolist(),
    }
    write_json(os.path.join(out, "expected.json"), expected)


if __name__ == "__main__":
    main(sys.argv[1])
