"""Camera sources for the robot: a USB camera, a video file or a folder of images.

:func:`open_camera` takes what ``losavoid robot --camera`` is given, a URL of the registry
``losavoid.io.urls`` (``losavoid schemes`` lists them) or its shorthand:

* ``usb://0`` or a whole number (``0``): the USB camera of that index
  (``cv2.VideoCapture(index)``);
* ``video:///path`` or a video file's path (anything OpenCV's FFmpeg back end reads:
  ``.avi``, ``.mp4``, ...);
* ``images:///folder?fps=30`` or a folder's path: its images (``.png``, ``.jpg``,
  ``.jpeg``, ``.bmp``, ``.tif``, ``.tiff``) in name order, served at ``fps`` frames per second.

``read()`` returns the next :class:`CameraFrame` (capture time on the caller's clock,
BGR image) or raises :class:`CameraError` with one line: no camera, an unreadable frame
(``cv2.imread`` of a broken file, a failed decode), the end of a file or folder, an
image of a size other than the calibration's. :class:`FrameWatchdog` turns a camera
that goes on delivering but says nothing new - the same time stamp, or the same image,
for ``timeout`` s - into the same kind of error.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from losavoid.io import urls

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
MAX_IMAGE_PIXELS = 4096 * 4096


class CameraError(RuntimeError):
    """The camera cannot give a usable frame; the message is one line."""


@dataclass(frozen=True)
class CameraFrame:
    """A frame: ``t`` (s, the source's clock at capture), ``image`` (BGR uint8), ``index``."""

    t: float
    image: np.ndarray
    index: int
    stamp: float | None = None  # the device's own time stamp (s), when it has one


class CameraSource:
    """Base: ``read()`` the next frame, ``close()``; ``name`` says what it is."""

    name = "camera"
    paced = False  # True: frames are read as fast as asked (a file): play at ``fps``
    fps: float | None = None

    def __init__(self, clock: Callable[[], float] = time.monotonic, size=None):
        self.clock = clock
        self.size = size  # (width, height) the frames must have, or None
        self.frames = 0

    def read(self) -> CameraFrame:
        """The next frame; raises :class:`CameraError` when there is none."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the device or file."""

    def _checked(self, image, what: str) -> np.ndarray:
        if image is None or not isinstance(image, np.ndarray) or image.size == 0:
            raise CameraError(f"camera {self.name}: {what}: unreadable frame")
        if image.ndim == 2:
            import cv2

            image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
            raise CameraError(
                f"camera {self.name}: {what}: not an 8-bit colour image "
                f"({image.dtype}, shape {image.shape})"
            )
        if self.size is not None and (image.shape[1], image.shape[0]) != tuple(self.size):
            raise CameraError(
                f"camera {self.name}: {what}: {image.shape[1]}x{image.shape[0]} pixels, "
                f"the calibration is {self.size[0]}x{self.size[1]}"
            )
        return image


class CaptureSource(CameraSource):
    """``cv2.VideoCapture`` of a device index or a video file."""

    def __init__(self, target: int | str, clock=time.monotonic, size=None):
        import cv2

        super().__init__(clock, size)
        self.name = f"{target}" if isinstance(target, int) else f"{Path(target).name}"
        self.is_file = not isinstance(target, int)
        self.paced = self.is_file
        quiet = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)  # one line, ours
        try:
            self._cap = cv2.VideoCapture(target) if self.is_file else cv2.VideoCapture(int(target))
        finally:
            cv2.utils.logging.setLogLevel(quiet)
        if not self._cap.isOpened():
            self._cap.release()
            what = f"video file {target}" if self.is_file else f"device {target}"
            raise CameraError(f"camera {self.name}: cannot open {what}")
        if not self.is_file and size is not None:
            self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, size[0])
            self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, size[1])
        fps = self._cap.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if fps and math.isfinite(fps) and fps > 0 else None

    def read(self) -> CameraFrame:
        import cv2

        ok, image = self._cap.read()
        t = self.clock()
        if not ok:
            if self.is_file:
                n = self.frames
                raise CameraError(f"camera {self.name}: no frame after frame {n} (end of file?)")
            raise CameraError(f"camera {self.name}: the device gave no frame")
        stamp = self._cap.get(cv2.CAP_PROP_POS_MSEC)
        image = self._checked(image, f"frame {self.frames}")
        self.frames += 1
        return CameraFrame(t, image, self.frames - 1, stamp / 1000.0 if stamp else None)

    def close(self) -> None:
        self._cap.release()


class FolderSource(CameraSource):
    """The images of a folder in name order, one each ``1 / fps`` s of the stamps."""

    def __init__(self, folder: str | Path, fps: float = 30.0, clock=time.monotonic, size=None):
        super().__init__(clock, size)
        folder = Path(folder)
        self.name = folder.name or str(folder)
        self.files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise CameraError(
                f"camera {self.name}: no images ({', '.join(IMAGE_SUFFIXES)}) in {folder}"
            )
        self.fps = float(fps)
        self.paced = True

    def read(self) -> CameraFrame:
        import cv2

        if self.frames >= len(self.files):
            raise CameraError(f"camera {self.name}: no frame after its {len(self.files)} images")
        path = self.files[self.frames]
        try:
            if path.stat().st_size > 64 * 1024 * 1024:
                raise CameraError(f"camera {self.name}: {path.name}: larger than 64 MiB")
            data = np.fromfile(path, np.uint8)
        except OSError as err:
            raise CameraError(f"camera {self.name}: {path.name}: {err.strerror}") from None
        self._check_dimensions(path)
        image = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
        image = self._checked(image, path.name)
        self.frames += 1
        return CameraFrame(self.clock(), image, self.frames - 1, (self.frames - 1) / self.fps)

    def _check_dimensions(self, path: Path) -> None:
        """Refuse an image whose header claims more than MAX_IMAGE_PIXELS (a bomb)."""
        from PIL import Image, UnidentifiedImageError

        try:
            with Image.open(path) as im:  # reads the header only
                w, h = im.size
        except Image.DecompressionBombError:
            raise CameraError(f"camera {self.name}: {path.name}: too many pixels") from None
        except (UnidentifiedImageError, OSError, ValueError):
            return  # not for PIL to judge: OpenCV's decode says whether it is readable
        if w * h > MAX_IMAGE_PIXELS:
            raise CameraError(f"camera {self.name}: {path.name}: {w}x{h} pixels, too large")


def _camera_fps(u, fps: float) -> float:
    urls.unknown_options(u, ("fps",) if u.scheme == "images" else (), CameraError)
    raw = u.options.get("fps")
    if raw is None:
        return fps
    try:
        value = float(raw)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0.0 < value <= 1000.0):
        raise CameraError(f"images: bad fps {raw!r} (a number in (0, 1000])")
    return value


def _check_camera(u) -> None:
    _camera_fps(u, 30.0)
    if u.scheme == "usb":
        if not u.netloc.isdigit() or u.path not in ("", "/"):
            raise CameraError(f"usb: bad device index in {u.url} (expected usb://0)")
    elif not u.path or u.path == "/":
        raise CameraError(f"{u.scheme}: missing path in {u.url} (expected {u.scheme}:///path)")


def _open_camera_url(u, fps: float = 30.0, clock=time.monotonic, size=None) -> CameraSource:
    if u.scheme == "usb":
        return CaptureSource(int(u.netloc), clock, size)
    path = Path(u.path)
    if u.scheme == "images":
        if not path.is_dir():
            raise CameraError(f"images: no such folder {path}")
        return FolderSource(path, _camera_fps(u, fps), clock, size)
    if not path.is_file():
        raise CameraError(f"video: no such file {path}")
    return CaptureSource(str(path), clock, size)


urls.set_error("camera", CameraError)
urls.register_scheme(
    "camera",
    "usb",
    _open_camera_url,
    check=_check_camera,
    example="usb://0",
    help="the USB camera of that index, through OpenCV (shorthand: 0)",
)
urls.register_scheme(
    "camera",
    "video",
    _open_camera_url,
    check=_check_camera,
    example="video:///path/run.mp4",
    help="a video file OpenCV's FFmpeg back end reads (shorthand: the path)",
)
urls.register_scheme(
    "camera",
    "images",
    _open_camera_url,
    check=_check_camera,
    example="images:///path/folder?fps=30",
    help="a folder's images in name order at fps frames per second (shorthand: the path)",
)


def open_camera(spec: str, fps: float = 30.0, clock=time.monotonic, size=None) -> CameraSource:
    """The camera ``spec`` names (module text); :class:`CameraError` when it cannot open."""
    text = str(spec).strip()
    if "://" in text:
        return urls.open_url("camera", text, fps=fps, clock=clock, size=size)
    if text.isdigit():
        return CaptureSource(int(text), clock, size)
    path = Path(text)
    if path.is_dir():
        return FolderSource(path, fps, clock, size)
    if path.is_file():
        return CaptureSource(str(path), clock, size)
    raise CameraError(f"camera {text}: no such device index, video file or image folder")


class FrameWatchdog:
    """Refuses a camera that says nothing new for ``timeout`` s (same stamp or same image).

    ``check(frame)`` returns the frame or raises :class:`CameraError`; ``stale(now)``
    says why the camera is stale ('' when it is not): no frame at all for ``timeout`` s.
    """

    def __init__(self, timeout: float = 0.5):
        self.timeout = float(timeout)
        self.last_new = None  # clock time of the last frame with something new
        self._stamp = None
        self._digest = None

    def check(self, frame: CameraFrame) -> CameraFrame:
        digest = hashlib.blake2b(
            np.ascontiguousarray(frame.image[::4, ::4]), digest_size=16
        ).digest()
        same_stamp = frame.stamp is not None and frame.stamp == self._stamp
        same_image = digest == self._digest
        if self.last_new is None or not (same_stamp or same_image):
            self.last_new = frame.t
        elif frame.t - self.last_new > self.timeout:
            what = "the same time stamp" if same_stamp else "the same image"
            age = frame.t - self.last_new
            raise CameraError(f"camera: {what} for {age:.2f} s (frozen; max {self.timeout:g} s)")
        self._stamp, self._digest = frame.stamp, digest
        return frame

    def stale(self, now: float) -> str:
        if self.last_new is None:
            return "camera: no frame yet"
        age = now - self.last_new
        if age > self.timeout:
            return f"camera: no new frame for {age:.2f} s (max {self.timeout:g} s)"
        return ""


__all__ = [
    "CameraError",
    "CameraFrame",
    "CameraSource",
    "CaptureSource",
    "FolderSource",
    "FrameWatchdog",
    "open_camera",
]
