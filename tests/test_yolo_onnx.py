"""YOLO decoding end to end through onnxruntime on tiny graphs that emit known tensors."""

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

from drivers.perception.yolo_onnx import YoloOnnxDetector, class_names_from_metadata, detect_layout, letterbox

NAMES = {0: "box", 1: "bottle", 2: "cup"}
# Image 640x480 -> letterbox 640x640: r = 1, pad_y = 80. Boxes below are in network pixels.


def _model(path, tensor: np.ndarray, names=NAMES):
    """A graph whose output is ``tensor`` (+ 0 * mean(images) so the input is used)."""
    const = numpy_helper.from_array(tensor.astype(np.float32), "const")
    nodes = [
        helper.make_node("ReduceMean", ["images"], ["m"], keepdims=0),
        helper.make_node("Mul", ["m", "zero"], ["z"]),
        helper.make_node("Add", ["const", "z"], ["output0"]),
    ]
    graph = helper.make_graph(
        nodes,
        "g",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, 640, 640])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, list(tensor.shape))],
        initializer=[const, numpy_helper.from_array(np.zeros((), np.float32), "zero")],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    if names is not None:
        helper.set_model_props(model, {"names": repr(names)})
    onnx.save(model, str(path))
    return str(path)


def _image():
    return np.zeros((480, 640, 3), np.uint8)


def _v8_tensor(n=8400):
    t = np.zeros((1, 4 + 3, n), np.float32)
    # (cx, cy, w, h) network px, class scores
    t[0, :, 0] = [100, 180, 40, 60, 0.9, 0.0, 0.0]  # box
    t[0, :, 1] = [102, 182, 40, 60, 0.8, 0.0, 0.0]  # same class, overlapping: suppressed
    t[0, :, 2] = [101, 181, 40, 60, 0.0, 0.7, 0.0]  # other class, same place: kept
    t[0, :, 3] = [400, 300, 80, 100, 0.0, 0.0, 0.6]  # cup
    t[0, :, 4] = [500, 300, 80, 100, 0.0, 0.0, 0.1]  # below threshold
    return t


def test_yolov8_layout_decodes_boxes_scores_classes_with_class_aware_nms(tmp_path):
    det = YoloOnnxDetector(_model(tmp_path / "v8.onnx", _v8_tensor()))
    assert det.layout == "yolov8"
    out = det.detect_image(_image())
    assert [(d.label, round(d.score, 3)) for d in out] == [("box", 0.9), ("bottle", 0.7), ("cup", 0.6)]
    np.testing.assert_allclose(out[0].box_xyxy_px, (80, 150 - 80, 120, 210 - 80), atol=1e-4)
    np.testing.assert_allclose(out[2].box_xyxy_px, (360, 250 - 80, 440, 350 - 80), atol=1e-4)


def test_yolov5_layout_multiplies_objectness_and_class(tmp_path):
    t = np.zeros((1, 25200, 5 + 3), np.float32)
    t[0, 0] = [320, 320, 100, 50, 0.9, 0.1, 0.8, 0.1]  # bottle 0.72
    t[0, 1] = [322, 321, 100, 50, 0.5, 0.0, 0.9, 0.0]  # bottle 0.45, suppressed
    t[0, 2] = [100, 100, 20, 20, 0.2, 0.0, 0.0, 1.0]  # objectness too low
    det = YoloOnnxDetector(_model(tmp_path / "v5.onnx", t))
    assert det.layout == "yolov5"
    out = det.detect_image(_image())
    assert len(out) == 1 and out[0].label == "bottle"
    assert out[0].score == pytest.approx(0.72, abs=1e-5)
    np.testing.assert_allclose(out[0].box_xyxy_px, (270, 295 - 80, 370, 345 - 80), atol=1e-4)


def test_nms_export_layout_is_passed_through_with_threshold(tmp_path):
    t = np.zeros((1, 300, 6), np.float32)
    t[0, 0] = [10, 90, 110, 190, 0.95, 2]
    t[0, 1] = [12, 92, 112, 192, 0.90, 2]  # already NMSed by the model: kept
    t[0, 2] = [0, 0, 5, 5, 0.05, 0]
    det = YoloOnnxDetector(_model(tmp_path / "e2e.onnx", t))
    assert det.layout == "nms"
    out = det.detect_image(_image())
    assert [d.label for d in out] == ["cup", "cup"]
    np.testing.assert_allclose(out[0].box_xyxy_px, (10, 10, 110, 110), atol=1e-4)


def test_site_file_names_override_metadata_and_missing_names_fall_back(tmp_path):
    path = _model(tmp_path / "n.onnx", _v8_tensor(), names=None)
    assert YoloOnnxDetector(path).detect_image(_image())[0].label == "class_0"
    assert YoloOnnxDetector(path, class_names=["crate", "b", "c"]).detect_image(_image())[0].label == "crate"


def test_metadata_names_accept_ultralytics_dict_literal():
    assert class_names_from_metadata({"names": "{0: 'person', 1: 'bicycle'}"}) == ["person", "bicycle"]


def test_unrecognised_output_shape_names_the_expected_layouts():
    with pytest.raises(ValueError, match="unrecognised shape"):
        detect_layout((1, 10, 10, 3))
    with pytest.raises(ValueError, match="YOLOv8"):
        detect_layout((1, 84, 8400), num_classes=3)


def test_letterbox_pads_with_114_and_keeps_aspect():
    img = np.full((480, 640, 3), 7, np.uint8)
    out, lb = letterbox(img, (640, 640))
    assert out.shape == (640, 640, 3) and lb.ratio == 1.0 and lb.pad_y_px == 80
    assert (out[:80] == 114).all() and (out[80:560] == 7).all()


def test_detect_on_rgbd_frame_filters_label_and_takes_centre_from_depth(tmp_path):
    from drivers.camera_types import CameraIntrinsics, RGBDFrame

    intr = CameraIntrinsics(600.0, 600.0, 320.0, 240.0, 640, 480)
    depth = np.full((480, 640), 1.5, np.float32)
    frame = RGBDFrame(_image(), depth, intr, stamp_s=3.0, frame_number=1)
    det = YoloOnnxDetector(_model(tmp_path / "v8.onnx", _v8_tensor()))
    (cup,) = det.detect(frame, label="cup")
    # Box centre (400, 220) px at 1.5 m.
    assert (cup.centre.x_m, cup.centre.y_m, cup.centre.z_m) == pytest.approx(
        ((400 - 320) / 600 * 1.5, (220 - 240) / 600 * 1.5, 1.5)
    )
    assert cup.stamp_s == 3.0 and cup.box.x1_px == pytest.approx(360.0)
