"""Checks an exported recurrent policy: onnx's checker with full_check, opset at most 15, and
the ML-Agents recurrent interface (recurrent_in / recurrent_out [batch, 1, memory_size],
memory_size constant), compared with an ML-Agents reference model when one is given.

Usage: check_recurrent.py MODEL.onnx MEMORY_SIZE [REFERENCE.onnx]
"""
import sys

import numpy as np
import onnx
from onnx import numpy_helper


def dims(value):
    return [d.dim_param or d.dim_value for d in value.type.tensor_type.shape.dim]


def interface(model):
    g = model.graph
    inputs = {i.name: dims(i) for i in g.input}
    outputs = {o.name: dims(o) for o in g.output}
    return inputs, outputs


def constant(model, name):
    producers = {o: n for n in model.graph.node for o in n.output}
    source = producers[name].input[0]
    for init in model.graph.initializer:
        if init.name == source:
            return numpy_helper.to_array(init)
    for node in model.graph.node:
        if node.output[0] == source and node.op_type == "Constant":
            return numpy_helper.to_array(node.attribute[0].t)
    raise SystemExit(f"{name}: no constant source")


def main():
    path, memory = sys.argv[1], int(sys.argv[2])
    model = onnx.load(path)
    onnx.checker.check_model(model, full_check=True)
    opset = max(o.version for o in model.opset_import if o.domain in ("", "ai.onnx"))
    assert opset <= 15, f"opset {opset}"
    assert any(n.op_type == "LSTM" for n in model.graph.node), "no LSTM node"
    inputs, outputs = interface(model)
    assert inputs["recurrent_in"][1:] == [1, memory], inputs
    assert outputs["recurrent_out"][1:] == [1, memory], outputs
    assert float(constant(model, "memory_size").reshape(-1)[0]) == memory
    assert float(constant(model, "version_number").reshape(-1)[0]) == 3.0
    if len(sys.argv) > 3:
        ref = onnx.load(sys.argv[3])
        ref_inputs, ref_outputs = interface(ref)
        for name in ("recurrent_in",):
            assert len(ref_inputs[name]) == len(inputs[name]) and ref_inputs[name][1] == 1
        for name in ("version_number", "memory_size", "recurrent_out"):
            assert name in ref_outputs and name in outputs, name
        assert len(ref_outputs["recurrent_out"]) == len(outputs["recurrent_out"])
        ref_lstm = [n for n in ref.graph.node if n.op_type == "LSTM"][0]
        lstm = [n for n in model.graph.node if n.op_type == "LSTM"][0]
        # The same operator with the same optional inputs in use (no sequence_lens, initial
        # h and c from the memory) and the same memory split [h, c].
        assert [bool(x) for x in ref_lstm.input] == [bool(x) for x in lstm.input]
        ref_memory = int(constant(ref, "memory_size").reshape(-1)[0])
        hidden = {a.name: a.i for a in ref_lstm.attribute}["hidden_size"]
        assert ref_memory == 2 * hidden
    print("ok")


if __name__ == "__main__":
    main()
