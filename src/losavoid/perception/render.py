"""What the robot's camera sees: a synthetic image of one obstacle, with a camera's faults.

The scene is a flat grey world with one obstacle, either

* a **sphere** of one colour (``kind="disc"``; its image is the disc-like ellipse a real
  ball makes, drawn exactly from the viewing rays with anti-aliased edges), or
* an **AprilTag** (``kind="marker"``): a tag36h11 of side ``marker_side`` (m, the black
  square) in a white quiet zone of one cell, facing the camera (turned by ``marker_yaw``
  rad about the vertical), drawn with ``cv2.warpPerspective``.

The image is rendered for the ideal pinhole and then bent by the camera's distortion (one
``cv2.remap`` through maps computed once). The faults a real camera adds, in order:
exposure gain, horizontal motion blur of ``blur`` pixels (the camera's turn during the
exposure), Gaussian pixel noise of ``noise`` grey levels drawn from a bank made once (a
fresh draw per frame costs more than the whole detection), and uint8 rounding.
Dropped frames, frame rate and latency belong to the loop (:mod:`losavoid.perception.loop`).

World frame: x, y on the floor (m), z up; the camera at height ``mount.z``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from losavoid.perception.camera import CameraMount, PinholeCamera

BACKGROUND = 120  # grey level of the world behind the obstacle
QUIET_CELLS = 1  # white cells around the tag's black border


@dataclass(frozen=True)
class Target:
    """The obstacle as the camera sees it.

    ``kind``: ``"disc"`` (a sphere of ``radius`` m, colour ``bgr``) or ``"marker"`` (a tag
    ``marker_id`` of side ``marker_side`` m, turned ``marker_yaw`` rad); ``z`` its centre's
    height (m; None: the camera's).
    """

    kind: str = "disc"
    radius: float = 0.2
    bgr: tuple[int, int, int] = (200, 60, 20)  # a blue ball (HSV hue about 104)
    marker_id: int = 0
    marker_side: float = 0.16
    marker_yaw: float = 0.0
    z: float | None = None


@dataclass(frozen=True)
class Faults:
    """Per-frame image faults: exposure ``gain``, ``blur`` (pixels), ``noise`` (grey levels)."""

    gain: float = 1.0
    blur: float = 0.0
    noise: float = 0.0


def camera_frame(points, cam_xy, cam_z, cam_yaw) -> np.ndarray:
    """Camera-frame coordinates (N x 3: right, down, forward) of world points (N x 3)."""
    p = np.asarray(points, float).reshape(-1, 3)
    dx, dy, dz = p[:, 0] - cam_xy[0], p[:, 1] - cam_xy[1], p[:, 2] - cam_z
    c, s = math.cos(cam_yaw), math.sin(cam_yaw)
    forward = dx * c + dy * s
    left = -dx * s + dy * c
    return np.column_stack((-left, -dz, forward))


def camera_pose(robot_x, robot_y, heading, mount: CameraMount, pan: float):
    """The camera's floor position (m, m) and yaw (rad) on a robot at that pose."""
    c, s = math.cos(heading), math.sin(heading)
    return (robot_x + c * mount.x - s * mount.y, robot_y + s * mount.x + c * mount.y), (
        heading + mount.yaw + pan
    )


class Renderer:
    """Renders one camera's images; holds its distortion maps, noise bank and tag texture."""

    def __init__(self, camera: PinholeCamera, target: Target, seed: int = 0, bank_size: int = 8):
        import cv2

        self.camera = camera
        self.target = target
        self._rng = np.random.default_rng(seed)
        h, w = camera.height, camera.width
        self._bank = self._rng.standard_normal((bank_size, h, w)).astype(np.float32)
        self._maps = None
        if camera.distorted:  # for each distorted pixel, where it lies in the ideal image
            vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
            pts = np.column_stack((uu.ravel(), vv.ravel())).reshape(-1, 1, 2)
            ideal = cv2.undistortPoints(pts, camera.matrix, camera.distortion, P=camera.matrix)
            ideal = ideal.reshape(h, w, 2).astype(np.float32)
            self._maps = (ideal[..., 0].copy(), ideal[..., 1].copy())
        if target.kind == "marker":
            cells = 8 + 2 * QUIET_CELLS  # tag36h11: 6x6 data bits and a one-cell black border
            px = 20
            dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
            tag = cv2.aruco.generateImageMarker(dictionary, target.marker_id, 8 * px, borderBits=1)
            tex = np.full((cells * px, cells * px), 255, np.uint8)
            q = QUIET_CELLS * px
            tex[q : q + 8 * px, q : q + 8 * px] = tag
            self._tex = tex
            self._tex_half = 0.5 * target.marker_side * cells / 8.0  # half-width incl. quiet zone
        elif target.kind != "disc":
            raise ValueError(f"target.kind: 'disc' or 'marker', got {target.kind!r}")
        self._bg = np.full((h, w, 3), BACKGROUND, np.uint8)
        self._bg[h // 2 :] = BACKGROUND - 30  # a floor darker than the wall

    def ideal(self, target_cam: np.ndarray) -> np.ndarray:
        """The ideal pinhole image (BGR uint8) with the target's centre at ``target_cam`` (3,)."""
        if self.target.kind == "disc":
            return self._sphere(target_cam)
        return self._marker(target_cam)

    def render(
        self,
        obstacle_xy,
        robot_pose,
        mount: CameraMount,
        pan: float = 0.0,
        faults: Faults = Faults(),
    ) -> np.ndarray:
        """The camera's image (BGR uint8) of the obstacle at ``obstacle_xy`` (m), seen from a pose.

        ``robot_pose`` is ``(x, y, heading)`` (m, m, rad); ``pan`` the servo's true angle.
        """
        import cv2

        cam_xy, yaw = camera_pose(*robot_pose, mount, pan)
        z = mount.z if self.target.z is None else self.target.z
        target_cam = camera_frame([[obstacle_xy[0], obstacle_xy[1], z]], cam_xy, mount.z, yaw)[0]
        img = self.ideal(target_cam)
        if self._maps is not None:
            img = cv2.remap(img, *self._maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return self.degrade(img, faults)

    def degrade(self, img: np.ndarray, faults: Faults) -> np.ndarray:
        """``img`` with exposure gain, horizontal motion blur and pixel noise (uint8)."""
        import cv2

        out = img.astype(np.float32)
        if faults.gain != 1.0:
            out *= faults.gain
        if faults.blur > 0.5:  # a box of the blur's length, centred (half weights at the ends)
            n = faults.blur
            m = int(np.ceil(n)) | 1  # odd: the kernel's centre on a pixel
            kernel = np.ones((1, m), np.float32)
            edge = 0.5 * (n - (m - 2))
            kernel[0, 0] = kernel[0, -1] = edge
            kernel /= kernel.sum()
            out = cv2.filter2D(out, -1, kernel, borderType=cv2.BORDER_REPLICATE)
        if faults.noise > 0.0:
            noise = self._bank[self._rng.integers(len(self._bank))]
            noise = np.roll(noise, int(self._rng.integers(noise.shape[1])), axis=1)
            out += faults.noise * noise[..., None]
        return np.clip(out + 0.5, 0, 255).astype(np.uint8)

    def _sphere(self, c: np.ndarray) -> np.ndarray:
        cam = self.camera
        img = self._bg.copy()
        rho = float(np.linalg.norm(c))
        r = self.target.radius
        if c[2] <= 0.0 or rho <= r:
            return img
        alpha = math.asin(r / rho)  # angular radius of the silhouette
        # the silhouette's bounding box from the cone's extreme rays (pinhole, z > 0)
        axis = c / rho
        if axis[2] <= math.sin(alpha):  # cone reaches behind the image plane: draw it all
            u0, u1, v0, v1 = 0, cam.width, 0, cam.height
        else:
            box = _cone_box(axis, alpha)
            u0 = max(int(cam.fx * box[0] + cam.cx) - 2, 0)
            u1 = min(int(cam.fx * box[1] + cam.cx) + 3, cam.width)
            v0 = max(int(cam.fy * box[2] + cam.cy) - 2, 0)
            v1 = min(int(cam.fy * box[3] + cam.cy) + 3, cam.height)
        if u0 >= u1 or v0 >= v1:
            return img
        vv, uu = np.mgrid[v0:v1, u0:u1]
        x = (uu - cam.cx) / cam.fx
        y = (vv - cam.cy) / cam.fy
        norm = np.sqrt(x * x + y * y + 1.0)
        cos_ang = (x * axis[0] + y * axis[1] + axis[2]) / norm
        ang = np.arccos(np.clip(cos_ang, -1.0, 1.0))
        pixel = (1.0 / cam.fx) / (1.0 + x * x)  # angular width of a pixel there, rad
        cover = np.clip((alpha - ang) / pixel + 0.5, 0.0, 1.0)[..., None]
        roi = img[v0:v1, u0:u1].astype(np.float32)
        colour = np.asarray(self.target.bgr, np.float32)
        img[v0:v1, u0:u1] = (roi * (1.0 - cover) + colour * cover + 0.5).astype(np.uint8)
        return img

    def _marker(self, c: np.ndarray) -> np.ndarray:
        import cv2

        cam = self.camera
        img = self._bg.copy()
        if c[2] <= 0.0:
            return img
        # the tag faces the camera, turned by marker_yaw about the vertical (camera's -y)
        view = math.atan2(c[0], c[2]) + self.target.marker_yaw
        right = np.array([math.cos(view), 0.0, -math.sin(view)])
        down = np.array([0.0, 1.0, 0.0])
        h = self._tex_half
        corners = np.array([c - h * right - h * down, c + h * right - h * down,
                            c + h * right + h * down, c - h * right + h * down])  # fmt: skip
        if np.any(corners[:, 2] <= 1e-3):
            return img
        uv = (corners[:, :2] / corners[:, 2:3]) * [cam.fx, cam.fy] + [cam.cx, cam.cy]
        n = self._tex.shape[0]
        src = np.array([[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]])
        H = cv2.getPerspectiveTransform(src.astype(np.float32), uv.astype(np.float32))
        u0, v0 = np.floor(uv.min(axis=0)).astype(int) - 1
        u1, v1 = np.ceil(uv.max(axis=0)).astype(int) + 2
        u0, v0 = max(u0, 0), max(v0, 0)
        u1, v1 = min(u1, cam.width), min(v1, cam.height)
        if u0 >= u1 or v0 >= v1:
            return img
        shift = np.array([[1, 0, -u0], [0, 1, -v0], [0, 0, 1]], float)
        size = (int(u1 - u0), int(v1 - v0))
        flags = cv2.INTER_AREA if np.ptp(uv[:, 0]) < n else cv2.INTER_LINEAR
        tex = cv2.warpPerspective(self._tex, shift @ H, size, flags=flags)
        mask = cv2.warpPerspective(
            np.ones_like(self._tex, np.float32), shift @ H, size, flags=cv2.INTER_LINEAR
        )[..., None]
        roi = img[v0:v1, u0:u1].astype(np.float32)
        img[v0:v1, u0:u1] = (roi * (1 - mask) + tex[..., None] * mask + 0.5).astype(np.uint8)
        return img


def _cone_box(axis: np.ndarray, alpha: float) -> tuple[float, float, float, float]:
    """Bounds (x_min, x_max, y_min, y_max) in normalised coordinates of a viewing cone."""
    # sample the cone's rim: 64 rays are enough for a box padded by two pixels
    a = axis / np.linalg.norm(axis)
    ref = np.array([0.0, 1.0, 0.0]) if abs(a[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(a, ref)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    t = np.linspace(0.0, 2.0 * np.pi, 64, endpoint=False)
    rays = math.cos(alpha) * a + math.sin(alpha) * (
        np.outer(np.cos(t), e1) + np.outer(np.sin(t), e2)
    )
    x = rays[:, 0] / rays[:, 2]
    y = rays[:, 1] / rays[:, 2]
    return float(x.min()), float(x.max()), float(y.min()), float(y.max())


__all__ = ["Faults", "Renderer", "Target", "camera_frame", "camera_pose"]
