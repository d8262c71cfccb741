"""Perception on the monitoring robot: detectors (YOLO via onnxruntime, geometric tabletop),
cuboid estimators (depth and monocular) and the shape sampler.

Everything here works in the camera optical frame (x right, y down, z forward), SI units.
"""
