"""YOLO detection through onnxruntime: letterbox, output-layout detection, decode, NMS, names.

Supported output layouts (detected from the output shape, see :func:`detect_layout`):

* ``yolov5``: (B, N, 5 + nc) rows ``[cx, cy, w, h, obj, cls...]``; score = obj * cls.
* ``yolov8`` (also YOLO11): (B, 4 + nc, N) channels-first, no objectness.
* ``nms``: end-to-end exports with NMS inside, (B, K, 6) rows ``[x1, y1, x2, y2, score, cls]``.

Box coordinates come out in pixels of the letterboxed network input and are mapped back to
the original image. No weights are shipped or downloaded: the model path is a site-file
setting (``perception.yolo.model_path``).
"""

from __future__ import annotations

import ast
import dataclasses
from collections.abc import Mapping, Sequence

import cv2
import numpy as np

from drivers.camera_types import RGBDFrame
from drivers.messages import BoundingBox2D, Detection, Vector3

LAYOUTS = ("yolov5", "yolov8", "nms")
#: End-to-end exports keep at most a few hundred boxes; raw heads have thousands of anchors.
_MAX_NMS_ROWS = 1000


@dataclasses.dataclass(frozen=True)
class Letterbox:
    """How an image was fitted into the network input: ``input = image * ratio + pad``."""

    ratio: float
    pad_x_px: float
    pad_y_px: float

    def to_image(self, boxes_xyxy: np.ndarray, width_px: int, height_px: int) -> np.ndarray:
        """Network-input boxes (n, 4) back to image pixels, clipped to the image."""
        b = np.asarray(boxes_xyxy, dtype=np.float64).copy()
        b[:, [0, 2]] = (b[:, [0, 2]] - self.pad_x_px) / self.ratio
        b[:, [1, 3]] = (b[:, [1, 3]] - self.pad_y_px) / self.ratio
        b[:, [0, 2]] = b[:, [0, 2]].clip(0, width_px)
        b[:, [1, 3]] = b[:, [1, 3]].clip(0, height_px)
        return b


def letterbox(
    image: np.ndarray, size_hw: tuple[int, int] = (640, 640), fill: int = 114
) -> tuple[np.ndarray, Letterbox]:
    """Resize keeping aspect ratio (r = min(H/h, W/w)) and pad to ``size_hw`` with ``fill``."""
    h, w = image.shape[:2]
    H, W = size_hw
    r = min(H / h, W / w)
    nw, nh = int(round(w * r)), int(round(h * r))
    resized = cv2.resize(image, (nw, nh), interpolation=cv2.INTER_LINEAR) if (nw, nh) != (w, h) else image
    dw, dh = (W - nw) / 2, (H - nh) / 2
    top, bottom = int(round(dh - 0.1)), int(round(dh + 0.1))
    left, right = int(round(dw - 0.1)), int(round(dw + 0.1))
    out = cv2.copyMakeBorder(resized, top, bottom, left, right, cv2.BORDER_CONSTANT, value=(fill, fill, fill))
    return out, Letterbox(r, float(left), float(top))


def detect_layout(shape: Sequence[int], num_classes: int | None = None) -> str:
    """Which YOLO layout an output of ``shape`` is.

    Raises:
        ValueError: the shape matches none of :data:`LAYOUTS`.
    """
    if len(shape) != 3:
        raise ValueError(
            f"YOLO ONNX output: unrecognised shape {tuple(shape)}, expected 3 dims (B, N, C) or (B, C, N)"
        )
    _, a, c = (int(s) for s in shape)
    if c == 6 and a <= _MAX_NMS_ROWS:
        return "nms"  # a YOLOv5 head with one class also has 6 columns, but thousands of rows
    if a < c:
        if a >= 5 and (num_classes is None or a == 4 + num_classes):
            return "yolov8"
    elif c >= 6 and (num_classes is None or c == 5 + num_classes):
        return "yolov5"
    raise ValueError(
        f"YOLO ONNX output: unrecognised shape {tuple(shape)} (num_classes={num_classes}); expected "
        "(B, N, 5+nc) for YOLOv5, (B, 4+nc, N) for YOLOv8/11 or (B, K<=1000, 6) for NMS exports"
    )


def _xywh_to_xyxy(b: np.ndarray) -> np.ndarray:
    out = np.empty_like(b)
    out[:, 0] = b[:, 0] - b[:, 2] / 2
    out[:, 1] = b[:, 1] - b[:, 3] / 2
    out[:, 2] = b[:, 0] + b[:, 2] / 2
    out[:, 3] = b[:, 1] + b[:, 3] / 2
    return out


def decode(
    output: np.ndarray,
    layout: str,
    conf_threshold: float = 0.25,
    iou_threshold: float = 0.45,
    max_detections: int = 300,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Decode the first image of a raw YOLO output and run class-aware NMS.

    Returns:
        (boxes (n, 4) xyxy in network-input pixels, scores (n,), class ids (n,) int).
    """
    out = np.asarray(output)[0]
    if layout == "nms":
        keep = out[:, 4] >= conf_threshold
        out = out[keep]
        return out[:, :4].astype(np.float64), out[:, 4].astype(np.float64), out[:, 5].astype(np.int64)
    if layout == "yolov8":
        # The best class score first, its argmax only where it passes: over all 8400 anchors
        # numpy's argmax took 1.3 ms, its max 0.1 ms (same boxes, scores and classes).
        cls_scores = out[4:]  # (nc, N)
        best = cls_scores.max(axis=0)
        keep = np.flatnonzero(best >= conf_threshold)
        cls = np.argmax(cls_scores[:, keep], axis=0)
        boxes = _xywh_to_xyxy(out[:4, keep].T.astype(np.float64))
        scores = best[keep].astype(np.float64)
        idx = nms(boxes, scores, cls, conf_threshold, iou_threshold)[:max_detections]
        return boxes[idx], scores[idx], cls[idx]
    if layout == "yolov5":
        rows = out
        obj = rows[:, 4]
        # Drop low-objectness rows before the (N, nc) product: most of the 25200 anchors.
        pre = obj >= conf_threshold
        rows, obj = rows[pre], obj[pre]
        cls_scores = rows[:, 5:] * obj[:, None]
    else:
        raise ValueError(f"YOLO decode: unknown layout {layout!r}, expected one of {LAYOUTS}")
    cls = np.argmax(cls_scores, axis=1)
    scores = cls_scores[np.arange(len(cls)), cls]
    keep = scores >= conf_threshold
    boxes = _xywh_to_xyxy(rows[keep, :4].astype(np.float64))
    scores, cls = scores[keep].astype(np.float64), cls[keep]
    idx = nms(boxes, scores, cls, conf_threshold, iou_threshold)[:max_detections]
    return boxes[idx], scores[idx], cls[idx]


def nms(
    boxes_xyxy: np.ndarray,
    scores: np.ndarray,
    class_ids: np.ndarray,
    conf_threshold: float,
    iou_threshold: float,
) -> np.ndarray:
    """Class-aware NMS (cv2.dnn.NMSBoxesBatched); indices sorted by descending score."""
    if len(boxes_xyxy) == 0:
        return np.zeros(0, dtype=np.int64)
    xywh = np.concatenate([boxes_xyxy[:, :2], boxes_xyxy[:, 2:] - boxes_xyxy[:, :2]], axis=1)
    idx = cv2.dnn.NMSBoxesBatched(
        xywh.tolist(), scores.tolist(), [int(c) for c in class_ids], conf_threshold, iou_threshold
    )
    idx = np.asarray(idx, dtype=np.int64).reshape(-1)
    return idx[np.argsort(-scores[idx], kind="stable")]


def class_names_from_metadata(metadata: Mapping[str, str]) -> list[str] | None:
    """Class names from ONNX custom metadata (Ultralytics: ``names`` = "{0: 'person', ...}")."""
    raw = metadata.get("names")
    if raw is None:
        return None
    try:
        value = ast.literal_eval(raw)
    except (ValueError, SyntaxError) as exc:
        raise ValueError(f"ONNX metadata 'names': expected a dict or list literal, got {raw[:60]!r}") from exc
    if isinstance(value, dict):
        return [str(value[k]) for k in sorted(value, key=int)]
    if isinstance(value, (list, tuple)):
        return [str(v) for v in value]
    raise ValueError(f"ONNX metadata 'names': expected a dict or list, got {type(value).__name__}")


@dataclasses.dataclass(frozen=True)
class BoxDetection:
    """One decoded image detection, image pixels."""

    box_xyxy_px: tuple[float, float, float, float]
    score: float
    class_id: int
    label: str


class YoloOnnxDetector:
    """YOLO detector on onnxruntime (CPU by default).

    Args:
        model_path: ONNX file (site file ``perception.yolo.model_path``).
        class_names: Names by class id; else the model's ``names`` metadata; else ``class_<id>``.
        conf_threshold: Minimum score, 0..1.
        iou_threshold: NMS IoU threshold, 0..1.
        input_size_hw: Network input (H, W), pixels, for models with dynamic input dims.
        threads: onnxruntime intra-op threads.
        frame_id: Frame name for the Detection centres.
    """

    def __init__(
        self,
        model_path: str,
        class_names: Sequence[str] | None = None,
        conf_threshold: float = 0.25,
        iou_threshold: float = 0.45,
        input_size_hw: tuple[int, int] = (640, 640),
        threads: int = 1,
        providers: Sequence[str] = ("CPUExecutionProvider",),
        frame_id: str = "monitor/camera",
    ) -> None:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(model_path), sess_options=opts, providers=list(providers))
        inp = self.session.get_inputs()[0]
        self._input_name = inp.name
        dims = inp.shape
        if len(dims) != 4:
            raise ValueError(f"{model_path}: input {inp.name!r} has shape {dims}, expected (B, 3, H, W)")
        h, w = dims[2], dims[3]
        self.input_size_hw = (
            (int(h), int(w)) if isinstance(h, int) and isinstance(w, int) else tuple(input_size_hw)
        )
        meta = self.session.get_modelmeta().custom_metadata_map
        self.class_names = list(class_names) if class_names else class_names_from_metadata(meta)
        out_shape = self.session.get_outputs()[0].shape
        self.layout = None
        if all(isinstance(s, int) for s in out_shape):
            self.layout = detect_layout(out_shape, len(self.class_names) if self.class_names else None)
        self.conf_threshold = conf_threshold
        self.iou_threshold = iou_threshold
        self.frame_id = frame_id

    def label(self, class_id: int) -> str:
        """Name of a class id."""
        if self.class_names and 0 <= class_id < len(self.class_names):
            return self.class_names[class_id]
        return f"class_{class_id}"

    def preprocess(self, image_bgr: np.ndarray) -> tuple[np.ndarray, Letterbox]:
        """Letterboxed NCHW float32 RGB in 0..1."""
        lb_img, lb = letterbox(image_bgr, self.input_size_hw)
        blob = cv2.dnn.blobFromImage(lb_img, scalefactor=1.0 / 255.0, swapRB=True)
        return blob.astype(np.float32, copy=False), lb

    def detect_image(self, image_bgr: np.ndarray) -> list[BoxDetection]:
        """Detect in one BGR image; boxes in its pixels."""
        blob, lb = self.preprocess(image_bgr)
        output = self.session.run(None, {self._input_name: blob})[0]
        return self.postprocess(output, lb, image_bgr.shape[1], image_bgr.shape[0])

    def postprocess(
        self, output: np.ndarray, lb: Letterbox, width_px: int, height_px: int
    ) -> list[BoxDetection]:
        """Decode a raw output (layout from its shape) into image-pixel detections."""
        layout = self.layout or detect_layout(
            output.shape, len(self.class_names) if self.class_names else None
        )
        boxes, scores, cls = decode(output, layout, self.conf_threshold, self.iou_threshold)
        boxes = lb.to_image(boxes, width_px, height_px)
        return [
            BoxDetection(tuple(float(v) for v in b), float(s), int(c), self.label(int(c)))
            for b, s, c in zip(boxes, scores, cls)
        ]

    def detect(self, frame: RGBDFrame, label: str | None = None) -> list[Detection]:
        """Detections with centres from the median depth of the box's central region.

        Centres are None when the frame has no valid depth there (monocular use).
        """
        out = []
        intr = frame.intrinsics
        for d in self.detect_image(frame.colour):
            if label is not None and d.label != label:
                continue
            x1, y1, x2, y2 = d.box_xyxy_px
            cx, cy = 0.5 * (x1 + x2), 0.5 * (y1 + y2)
            hw, hh = max(1, int((x2 - x1) / 6)), max(1, int((y2 - y1) / 6))
            patch = frame.depth_m[
                max(0, int(cy) - hh) : int(cy) + hh + 1, max(0, int(cx) - hw) : int(cx) + hw + 1
            ]
            valid = patch[patch > 0]
            z = float(np.median(valid)) if valid.size else None
            centre = (
                None
                if z is None
                else Vector3(
                    frame_id=self.frame_id,
                    x_m=(cx - intr.cx_px) / intr.fx_px * z,
                    y_m=(cy - intr.cy_px) / intr.fy_px * z,
                    z_m=z,
                )
            )
            out.append(
                Detection(
                    label=d.label,
                    score=min(1.0, max(0.0, d.score)),
                    box=BoundingBox2D(x1_px=x1, y1_px=y1, x2_px=x2, y2_px=y2),
                    centre=centre,
                    stamp_s=frame.stamp_s,
                )
            )
        return out
