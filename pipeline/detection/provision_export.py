"""Run by `model_store.fetch` inside the throwaway export environment, never imported by panotrack.

    python provision_export.py WEIGHTS.pt IMGSZ

Exports Ultralytics pose weights to ONNX (dynamic batch and size, simplified) beside the weights.
"""
import os
import sys

os.environ["YOLO_OFFLINE"] = "1"  # the exporter must not try to install or download anything

from ultralytics import YOLO  # noqa: E402  (only in the export environment)

if __name__ == "__main__":
    out = YOLO(sys.argv[1]).export(format="onnx", dynamic=True, simplify=True, imgsz=int(sys.argv[2]))
    print("EXPORTED", out)
