"""Deterministic actions of an ML-Agents-interface ONNX model, computed with ONNX Runtime.

Usage: ort_reference.py SPEC.json

SPEC holds: model, obs_path (float32 rows, the observation inputs concatenated in order),
out_path (written: float32 rows of actions; with memory also OUT.memory, the
recurrent_out of every run), batch (rows per run; memory models use 1),
carry_memory (feed recurrent_out back as recurrent_in; else zeros every step).

The action is `deterministic_continuous_actions`, `deterministic_discrete_actions`, or — for
models that only sample discrete actions — the argmax of each Multinomial's input, found in the
graph and added as an extra output.
"""
import json
import sys

import numpy as np
import onnx
import onnxruntime as ort


def multinomial_sources(graph):
    producers = {o: n for n in graph.node for o in n.output}
    node = producers["discrete_actions"]
    heads = node.input if node.op_type == "Concat" else ["discrete_actions"]
    sources = []
    for name in heads:
        n = producers[name]
        while n.op_type != "Multinomial":
            n = producers[n.input[0]]
        sources.append(n.input[0])
    return sources


def main():
    spec = json.load(open(sys.argv[1]))
    model = onnx.load(spec["model"])
    outputs = {o.name for o in model.graph.output}
    extra = []
    if "deterministic_continuous_actions" in outputs:
        action = ["deterministic_continuous_actions"]
    elif "deterministic_discrete_actions" in outputs:
        action = ["deterministic_discrete_actions"]
    else:
        extra = multinomial_sources(model.graph)
        for name in extra:
            model.graph.output.append(onnx.helper.make_empty_tensor_value_info(name))
            model.graph.output[-1].type.tensor_type.elem_type = onnx.TensorProto.FLOAT
        action = extra
    options = ort.SessionOptions()
    options.log_severity_level = 3
    session = ort.InferenceSession(model.SerializeToString(), options, providers=["CPUExecutionProvider"])

    inputs = {i.name: i.shape for i in session.get_inputs()}
    obs_names = sorted((n for n in inputs if n.startswith("obs_")), key=lambda n: int(n[4:]))
    widths = [inputs[n][1] for n in obs_names]
    obs = np.fromfile(spec["obs_path"], dtype="<f4").reshape(-1, sum(widths))
    memory = inputs["recurrent_in"][2] if "recurrent_in" in inputs else 0
    batch = spec["batch"]
    state = None
    rows = []
    states = []
    for start in range(0, len(obs), batch):
        chunk = obs[start:start + batch]
        feed = {}
        offset = 0
        for name, width in zip(obs_names, widths):
            feed[name] = np.ascontiguousarray(chunk[:, offset:offset + width])
            offset += width
        if "action_masks" in inputs:
            feed["action_masks"] = np.ones((len(chunk), inputs["action_masks"][1]), dtype=np.float32)
        if memory:
            if state is None or not spec["carry_memory"]:
                state = np.zeros((len(chunk), 1, memory), dtype=np.float32)
            feed["recurrent_in"] = state
        names = action + (["recurrent_out"] if memory else [])
        result = dict(zip(names, session.run(names, feed)))
        if memory:
            state = result["recurrent_out"].reshape(len(chunk), 1, memory)
            states.append(state.reshape(-1))
        if extra:
            rows.append(np.stack([result[n].argmax(axis=1) for n in extra], axis=1).astype(np.float32))
        else:
            rows.append(result[action[0]].astype(np.float32))
    np.concatenate(rows).astype("<f4").tofile(spec["out_path"])
    if states:
        np.concatenate(states).astype("<f4").tofile(spec["out_path"] + ".memory")
    print(f"ok: {len(obs)} rows, action from {action}")


if __name__ == "__main__":
    main()
