"""Tiny ONNX files with the wrong layout, built with the `onnx` package (test dependency)."""
from __future__ import annotations

from pathlib import Path


def write_wrong_output_model(path: Path, declared_channels: int | str = "c") -> Path:
    """images [N,3,H,W] -> Reshape to [N, 3, H*W]: an 'output' with 3 channels instead of 56.

    declared_channels is what the graph *says* the channel axis is (a symbolic name, 56, or 3),
    so both the load-time and the run-time checks can be exercised.
    """
    import onnx
    from onnx import TensorProto, helper

    shape = helper.make_tensor("shape", TensorProto.INT64, [3], [0, 3, -1])
    node = helper.make_node("Reshape", ["images", "shape"], ["output0"])
    graph = helper.make_graph(
        [node],
        "wrong_pose",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, ["batch", 3, "height", "width"])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, ["batch", declared_channels, "anchors"])],
        initializer=[shape],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.save(model, str(path))
    return path
