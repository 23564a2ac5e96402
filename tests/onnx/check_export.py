"""Check an aero-exported ONNX policy with onnx's checker and ONNX Runtime.

Usage: check_export.py SPEC.json

SPEC holds: model (path), obs_path (float32 little-endian, rows of obs_size), out_path
(written: deterministic actions as float32 rows), obs_size, kind ("continuous" or
"discrete"), act_size (n or number of branches), branches (discrete), action_std (continuous:
expected standard deviation of the unclipped sample, per action).
Exits non-zero with a message on the first failed check.
"""
import json
import math
import sys

import numpy as np
import onnx
import onnxruntime as ort

ALLOWED_OPS = {
    "Gemm", "MatMul", "Add", "Sub", "Mul", "Div", "Tanh", "Sigmoid", "Relu", "Exp", "Clip",
    "Concat", "Slice", "Identity", "Constant", "Transpose", "Reshape", "Squeeze", "LSTM",
    "RandomNormalLike",
    # Discrete heads, as in ML-Agents' own discrete exports.
    "ArgMax", "Multinomial",
}


def fail(message):
    sys.exit(f"check_export: {message}")


def main():
    spec = json.load(open(sys.argv[1]))
    model = onnx.load(spec["model"])
    onnx.checker.check_model(model, full_check=True)

    opsets = [o.version for o in model.opset_import if o.domain in ("", "ai.onnx")]
    if not opsets or not all(9 <= v <= 15 for v in opsets):
        fail(f"opset {opsets} outside 9..15")
    ops = {n.op_type for n in model.graph.node}
    if not ops <= ALLOWED_OPS:
        fail(f"operators outside the allowed list: {sorted(ops - ALLOWED_OPS)}")
    if model.producer_name != "aero":
        fail(f"producer {model.producer_name!r}")
    meta = {p.key: p.value for p in model.metadata_props}
    for key in ("aero_version", "observation_size", "action_size", "training_config"):
        if key not in meta:
            fail(f"metadata {key} missing")
    if int(meta["observation_size"]) != spec["obs_size"] or int(meta["action_size"]) != spec["act_size"]:
        fail(f"metadata sizes {meta}")
    json.loads(meta["training_config"])

    kind = spec["kind"]
    constants = {"version_number", "memory_size", f"{kind}_action_output_shape"}
    expected_inputs = ["obs_0"] + (["action_masks"] if kind == "discrete" else [])
    if [i.name for i in model.graph.input] != expected_inputs:
        fail(f"inputs {[i.name for i in model.graph.input]}")
    expected_outputs = {"version_number", "memory_size", f"{kind}_actions",
                        f"{kind}_action_output_shape", f"deterministic_{kind}_actions"}
    if {o.name for o in model.graph.output} != expected_outputs:
        fail(f"outputs {[o.name for o in model.graph.output]}")
    for value in list(model.graph.input) + list(model.graph.output):
        if value.name in constants:
            continue
        first = value.type.tensor_type.shape.dim[0]
        if not first.dim_param:
            fail(f"{value.name}: batch axis is not dynamic")

    session = ort.InferenceSession(spec["model"], providers=["CPUExecutionProvider"])
    obs = np.fromfile(spec["obs_path"], dtype="<f4").reshape(-1, spec["obs_size"])
    rows = obs.shape[0]
    total_logits = sum(spec.get("branches", []))

    def run(batch, masks=None):
        feed = {"obs_0": batch}
        if kind == "discrete":
            feed["action_masks"] = masks if masks is not None else np.ones(
                (batch.shape[0], total_logits), dtype=np.float32)
        names = [o.name for o in session.get_outputs()]
        return dict(zip(names, session.run(None, feed)))

    first = run(obs[:1])
    if first["version_number"].tolist() != [3.0]:
        fail(f"version_number {first['version_number']}")
    if first["memory_size"].tolist() != [0.0]:
        fail(f"memory_size {first['memory_size']}")
    shape = first[f"{kind}_action_output_shape"]
    if kind == "continuous":
        if shape.shape != (1,) or shape.tolist() != [float(spec["act_size"])]:
            fail(f"continuous_action_output_shape {shape}")
    else:
        if shape.shape != (1, len(spec["branches"])) or shape[0].tolist() != [float(b) for b in spec["branches"]]:
            fail(f"discrete_action_output_shape {shape}")

    det_name = f"deterministic_{kind}_actions"
    singles = np.concatenate([run(obs[k:k + 1])[det_name] for k in range(rows)])
    batched = np.concatenate([run(obs[k:k + 64])[det_name] for k in range(0, rows, 64)])
    if singles.shape != (rows, spec["act_size"]):
        fail(f"{det_name} shape {singles.shape}")
    if not np.array_equal(singles, batched):
        fail("batch 1 and batch 64 disagree")
    singles.astype("<f4").tofile(spec["out_path"])

    many = np.repeat(obs[:1], 20000, axis=0)
    out = run(many)
    sampled = out[f"{kind}_actions"]
    if kind == "continuous":
        det = out[det_name][0]
        std = np.array(spec["action_std"], dtype=np.float64)
        # The sample is clip(N(mean, std), -3, 3) / 3: compare with that law's moments.
        mean_raw = det * 3.0
        for j in range(spec["act_size"]):
            m, s = clipped_normal_moments(float(mean_raw[j]), float(std[j]), -3.0, 3.0)
            got_mean = float(sampled[:, j].astype(np.float64).mean()) * 3.0
            got_std = float(sampled[:, j].astype(np.float64).std()) * 3.0
            if abs(got_mean - m) > 5.0 * s / math.sqrt(len(sampled)) + 1e-6:
                fail(f"sample mean {got_mean} vs {m} (action {j})")
            if abs(got_std - s) > 0.05 * s + 1e-6:
                fail(f"sample std {got_std} vs {s} (action {j})")
    else:
        if sampled.dtype != np.int64:
            fail(f"discrete_actions dtype {sampled.dtype}")
        for b, size in enumerate(spec["branches"]):
            if sampled[:, b].min() < 0 or sampled[:, b].max() >= size:
                fail(f"branch {b}: sampled index out of range")
        # Masking out each branch's greedy choice: the greedy choice moves and no sample
        # lands on a masked option.
        greedy = out[det_name][0]
        masks = np.ones((len(many), total_logits), dtype=np.float32)
        start = 0
        for b, size in enumerate(spec["branches"]):
            if size > 1:
                masks[:, start + int(greedy[b])] = 0.0
            start += size
        masked = run(many, masks)
        start = 0
        for b, size in enumerate(spec["branches"]):
            if size > 1:
                if int(masked[det_name][0][b]) == int(greedy[b]):
                    fail(f"branch {b}: mask ignored by the deterministic action")
                if (masked["discrete_actions"][:, b] == int(greedy[b])).any():
                    fail(f"branch {b}: a masked option was sampled")
            start += size
    print(f"ok: {rows} observations, outputs {sorted(first)}")


def clipped_normal_moments(mu, sigma, lo, hi):
    """Mean and standard deviation of clip(X, lo, hi) for X ~ N(mu, sigma)."""
    def pdf(z):
        return math.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)

    def cdf(z):
        return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))

    a, b = (lo - mu) / sigma, (hi - mu) / sigma
    p_lo, p_hi = cdf(a), 1.0 - cdf(b)
    inside = cdf(b) - cdf(a)
    # Moments of X restricted to [lo, hi] (unnormalised), then add the clipped masses.
    m1 = mu * inside + sigma * (pdf(a) - pdf(b))
    m2 = (mu * mu + sigma * sigma) * inside + sigma * ((lo + mu) * pdf(a) - (hi + mu) * pdf(b))
    mean = m1 + lo * p_lo + hi * p_hi
    second = m2 + lo * lo * p_lo + hi * hi * p_hi
    return mean, math.sqrt(max(second - mean * mean, 0.0))


if __name__ == "__main__":
    main()
