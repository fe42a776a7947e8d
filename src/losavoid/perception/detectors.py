"""Obstacle detectors on camera images: each returns a :class:`Detection` or None.

* :class:`MarkerDetector`: an AprilTag (tag36h11 by default) through OpenCV's
  ``cv2.aruco.ArucoDetector`` with sub-pixel corners (``CORNER_REFINE_SUBPIX``). The
  bearing is that of the tag's centre (the crossing of its diagonals, which perspective
  keeps); the apparent size is the mean angle the tag's two vertical edges subtend, so a
  tag turned about the vertical axis keeps its size. For a tag of side ``s`` at distance
  ``rho`` the size is ``2 atan(s / 2 rho)``; the ``los-size`` trigger's ``diameter`` is
  then ``s`` (``2 asin`` and ``2 atan`` differ by 0.3 % at 1 m for s = 0.16 m).
* :class:`BlobDetector`: an unmarked obstacle of one colour, by an HSV threshold and the
  moments of its largest connected region (found first on every second pixel, then
  measured at full resolution in a window around it). The bearing is the mean of the
  directions of the region's left and right edges (for a sphere at the camera's height
  exactly its centre's, perspective included); the edges are ``centroid -+ 2 sqrt(mu20 /
  m00)``, the horizontal semi-extent of a filled ellipse. The size is the angle between
  the top and bottom of the region (``centroid -+ 2 sqrt(mu02 / m00)``): a sphere's is
  ``2 asin(r / rho)`` too, and a turning robot's motion blur, sideways, does not widen it.
* :class:`AprilTagDetector` (optional, ``pip install losavoid[apriltag]``): the same
  tag through ``pupil-apriltags``.

Bearings are in the camera (rad, left of the optical axis positive); the caller adds the
mount and the pan angle (:func:`losavoid.perception.camera.body_bearing`). Images are
``uint8``, grey (H x W) or BGR (H x W x 3), of the camera's size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from losavoid.perception.camera import PinholeCamera, angle_between


@dataclass(frozen=True)
class Detection:
    """One detected obstacle: ``bearing`` and ``size`` (rad, camera), ``confidence`` in [0, 1].

    ``center`` is the target's centre in pixels (u, v); ``corners`` the tag's four corners
    (4 x 2 pixels) or None.
    """

    bearing: float
    size: float
    confidence: float
    center: tuple[float, float]
    corners: np.ndarray | None = None


COARSE = 2  # the blob detector's first pass reads every COARSE-th pixel each way


def _grey(image: np.ndarray) -> np.ndarray:
    import cv2

    if image.ndim == 2:
        return image
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


def _check_image(image: np.ndarray, camera: PinholeCamera) -> None:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise ValueError("image: must be a uint8 array")
    if image.shape[:2] != (camera.height, camera.width):
        raise ValueError(
            f"image: {image.shape[1]}x{image.shape[0]} pixels, the camera's calibration is "
            f"{camera.width}x{camera.height}"
        )


def tag_detection(corners: np.ndarray, camera: PinholeCamera, confidence: float) -> Detection:
    """Bearing and size of a tag from its four corners (pixels, in OpenCV's order)."""
    c = np.asarray(corners, float).reshape(4, 2)
    n = np.column_stack((camera.normalized(c), np.ones(4)))
    # the centre: where the diagonals (0-2 and 1-3) cross, in normalised coordinates
    centre = np.cross(np.cross(n[0], n[2]), np.cross(n[1], n[3]))
    centre = centre[:2] / centre[2]
    bearing = float(-np.arctan(centre[0]))
    # vertical edges: OpenCV orders corners clockwise from the tag's top-left (0-1 top,
    # 1-2 right, 2-3 bottom, 3-0 left); a tag may be upright in any of four ways, so take
    # the two edges whose image direction is the more vertical
    edges = [(0, 1), (1, 2), (2, 3), (3, 0)]
    steep = sorted(edges, key=lambda e: -abs(c[e[1], 1] - c[e[0], 1]))[:2]
    a = np.array([c[i] for i, _ in steep])
    b = np.array([c[j] for _, j in steep])
    size = float(np.mean(angle_between(a, b, camera)))
    uv = camera.project(np.array([[centre[0], centre[1], 1.0]]))[0]
    return Detection(bearing, size, confidence, (float(uv[0]), float(uv[1])), c)


class MarkerDetector:
    """AprilTag/ArUco markers through ``cv2.aruco.ArucoDetector`` (sub-pixel corners).

    ``marker_id``: the one tag that marks the obstacle (None: the largest tag seen).
    Confidence: 1 for a decoded tag whose corners span at least ``min_pixels`` pixels on
    each side, falling linearly to 0 at a quarter of that.
    """

    def __init__(
        self,
        camera: PinholeCamera,
        dictionary: str = "DICT_APRILTAG_36h11",
        marker_id: int | None = None,
        min_pixels: float = 12.0,
    ):
        import cv2

        if not hasattr(cv2.aruco, dictionary) or not dictionary.startswith("DICT_"):
            raise ValueError(f"dictionary: not an OpenCV ArUco dictionary, got {dictionary!r}")
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self._detector = cv2.aruco.ArucoDetector(
            cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)), params
        )
        self.camera = camera
        self.marker_id = marker_id
        self.min_pixels = float(min_pixels)

    def detect(self, image: np.ndarray) -> Detection | None:
        """The marker in ``image``, or None."""
        _check_image(image, self.camera)
        corners, ids, _rejected = self._detector.detectMarkers(_grey(image))
        if ids is None or len(ids) == 0:
            return None
        best, best_side = None, -1.0
        for c, i in zip(corners, ids.ravel(), strict=True):
            if self.marker_id is not None and int(i) != self.marker_id:
                continue
            c = c.reshape(4, 2)
            side = float(np.min(np.linalg.norm(c - np.roll(c, 1, axis=0), axis=1)))
            if side > best_side:
                best, best_side = c, side
        if best is None:
            return None
        conf = float(np.clip((best_side - 0.25 * self.min_pixels) / (0.75 * self.min_pixels), 0, 1))
        return tag_detection(best, self.camera, conf)


class AprilTagDetector:
    """tag36h11 through ``pupil-apriltags`` (optional); the same outputs as MarkerDetector."""

    def __init__(
        self,
        camera: PinholeCamera,
        family: str = "tag36h11",
        marker_id: int | None = None,
        quad_sigma: float = 0.0,
    ):
        try:
            from pupil_apriltags import Detector
        except ImportError:
            raise ValueError(
                "detector apriltag: needs pupil-apriltags (pip install 'losavoid[apriltag]')"
            ) from None
        self._detector = Detector(families=family, quad_sigma=quad_sigma)
        self.camera = camera
        self.marker_id = marker_id

    def detect(self, image: np.ndarray) -> Detection | None:
        """The marker in ``image``, or None."""
        _check_image(image, self.camera)
        found = [
            d
            for d in self._detector.detect(_grey(image))
            if self.marker_id is None or d.tag_id == self.marker_id
        ]
        if not found:
            return None
        d = max(found, key=lambda d: d.decision_margin)
        # pupil-apriltags orders corners counter-clockwise from bottom-left: reorder to
        # OpenCV's clockwise from top-left
        c = np.asarray(d.corners, float)[[3, 2, 1, 0]]
        return tag_detection(c, self.camera, float(np.clip(d.decision_margin / 50.0, 0, 1)))


class BlobDetector:
    """An obstacle of one colour: HSV threshold, largest connected region, its moments.

    ``hsv_low``/``hsv_high``: OpenCV's HSV bounds (H 0-179, S and V 0-255); a hue range
    that wraps (red) is given with ``hsv_low[0] > hsv_high[0]``. ``min_area`` (pixels):
    smaller regions are not obstacles. Confidence: how much of the region's bounding
    ellipse it fills (a disc: 1), times its area ramp up to ``4 min_area``, halved for a
    region the image's left or right side cuts (its size is then its vertical extent and
    its bearing half that in from the edge seen); a region cut on two sides is no detection.
    """

    def __init__(
        self,
        camera: PinholeCamera,
        hsv_low: tuple[int, int, int] = (100, 120, 60),
        hsv_high: tuple[int, int, int] = (130, 255, 255),
        min_area: float = 12.0,
    ):
        self.camera = camera
        self.hsv_low = tuple(int(v) for v in hsv_low)
        self.hsv_high = tuple(int(v) for v in hsv_high)
        self.min_area = float(min_area)

    def mask(self, image: np.ndarray) -> np.ndarray:
        """The pixels whose colour is in range (uint8, 255 inside)."""
        import cv2

        hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
        lo, hi = self.hsv_low, self.hsv_high
        if lo[0] <= hi[0]:
            return cv2.inRange(hsv, lo, hi)
        a = cv2.inRange(hsv, (0, lo[1], lo[2]), (hi[0], hi[1], hi[2]))
        b = cv2.inRange(hsv, (lo[0], lo[1], lo[2]), (179, hi[1], hi[2]))
        return cv2.bitwise_or(a, b)

    def detect(self, image: np.ndarray) -> Detection | None:
        """The largest blob of the colour in ``image`` (BGR), or None."""
        import cv2

        _check_image(image, self.camera)
        if image.ndim != 3:
            raise ValueError("image: the colour detector needs a BGR image")
        # coarse pass on every second pixel: where the largest region is
        height, width = image.shape[:2]
        small = cv2.resize(image, (width // COARSE, height // COARSE),
                           interpolation=cv2.INTER_NEAREST)  # fmt: skip
        contours, _ = cv2.findContours(self.mask(small), cv2.RETR_EXTERNAL,
                                       cv2.CHAIN_APPROX_SIMPLE)  # fmt: skip
        if not contours:
            return None
        rects = [cv2.boundingRect(c) for c in contours]
        areas = [cv2.contourArea(c) + 0.5 * cv2.arcLength(c, True) + 1.0 for c in contours]
        best = int(np.argmax(areas))
        if areas[best] * COARSE * COARSE < 0.5 * self.min_area:
            return None
        cx0, cy0, cw, ch = rects[best]
        rx0, ry0 = max(COARSE * cx0 - 2 * COARSE, 0), max(COARSE * cy0 - 2 * COARSE, 0)
        rx1 = min(COARSE * (cx0 + cw) + 2 * COARSE, width)
        ry1 = min(COARSE * (cy0 + ch) + 2 * COARSE, height)
        # fine pass in that window, at full resolution
        mask = self.mask(np.ascontiguousarray(image[ry0:ry1, rx0:rx1]))
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n <= 1:
            return None
        k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        if stats[k, cv2.CC_STAT_AREA] < self.min_area:
            return None
        lx0, ly0, w, h = (int(stats[k, j]) for j in range(4))
        region = (labels[ly0 : ly0 + h, lx0 : lx0 + w] == k).astype(np.uint8)
        x0, y0 = rx0 + lx0, ry0 + ly0
        m = cv2.moments(region, binaryImage=True)
        m00 = m["m00"]
        u = x0 + m["m10"] / m00
        v = y0 + m["m01"] / m00
        half = 2.0 * np.sqrt(max(m["mu20"] / m00, 0.0))  # horizontal semi-extent of an ellipse
        half_v = 2.0 * np.sqrt(max(m["mu02"] / m00, 0.0))
        pts = np.array([[u - half, v], [u + half, v]])
        left, right = -np.arctan(self.camera.normalized(pts)[:, 0])
        fill = m00 / max(np.pi * half * half_v, 1e-9)
        conf = float(np.clip(min(fill, 1.0 / max(fill, 1e-9)), 0, 1))
        conf *= float(np.clip(m00 / (4.0 * self.min_area), 0, 1))
        cut_left, cut_right = x0 == 0, x0 + w == self.camera.width
        cut_v = y0 == 0 or y0 + h == self.camera.height
        if (cut_left or cut_right) and not (cut_left and cut_right) and not cut_v:
            # cut by the image's side: the size from the vertical extent (kept whole), the
            # bearing half a size in from the edge that is seen
            col = float(x0 if cut_left else x0 + w - 1)  # the tallest column, at the cut
            size = float(angle_between([[col, y0 - 0.5]], [[col, y0 + h - 0.5]], self.camera)[0])
            edge = x0 + w - 0.5 if cut_left else x0 - 0.5
            seen = float(-np.arctan(self.camera.normalized([[edge, v]])[0, 0]))
            bearing = seen + 0.5 * size if cut_left else seen - 0.5 * size
            return Detection(float(bearing), size, 0.5 * conf, (u, v))
        if cut_left or cut_right or cut_v:
            return None  # cut on two sides: neither its size nor its centre is known
        # the size from the vertical extent: the robot's turns blur images sideways only
        size_v = float(angle_between([[u, v - half_v]], [[u, v + half_v]], self.camera)[0])
        return Detection(float(0.5 * (left + right)), size_v, conf, (u, v))


DETECTORS = {"marker": MarkerDetector, "blob": BlobDetector, "apriltag": AprilTagDetector}

__all__ = [
    "DETECTORS",
    "AprilTagDetector",
    "BlobDetector",
    "Detection",
    "MarkerDetector",
    "tag_detection",
]
