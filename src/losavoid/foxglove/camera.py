"""A camera run's frames and detections on Foxglove channels.

``/camera/image``: the kept frames (JPEG, foxglove.CompressedImage); ``/camera/detection``:
one JSON message per frame: ``{"status": "detected" | "missed" | "dropped", "bearing",
"size" (rad, camera frame), "confidence", "pan" (rad, the encoder at capture)}``.
"""

from __future__ import annotations

TOPIC_IMAGE = "/camera/image"
TOPIC_DETECTION = "/camera/detection"


def log_camera(log, camera_log) -> None:
    """Log every frame of ``camera_log`` (a ``CameraLog``) into the ``SceneLog`` ``log``."""
    import cv2

    for f in camera_log.frames:
        d = f.detection
        status = "dropped" if f.dropped else "missed" if d is None else "detected"
        payload = {"status": status, "pan": f.pan, "blur_px": f.blur}
        if d is not None:
            payload.update(bearing=d.bearing, size=d.size, confidence=d.confidence)
        log.log_json(TOPIC_DETECTION, f.t, payload)
        if f.image is not None:
            ok, jpeg = cv2.imencode(".jpg", f.image, [cv2.IMWRITE_JPEG_QUALITY, 80])
            if ok:
                log.log_image(TOPIC_IMAGE, f.t, jpeg.tobytes())


__all__ = ["TOPIC_DETECTION", "TOPIC_IMAGE", "log_camera"]
