"""Cameras: view and projection matrices, automatic framing, and the whitepaper sample's
orbit / zoom / translate controls. Pure numpy, no GL."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import UserError


@dataclass(frozen=True)
class Camera:
    """A camera: world-from-camera pose (camera looks down its local -Z, +Y up) and a lens.

    kind is "perspective" (yfov in radians) or "orthographic" (ymag, the half height).
    znear / zfar are filled in from the scene bounds by `fit_clip_planes`.
    """

    pose: np.ndarray  # 4x4 world-from-camera
    kind: str = "perspective"
    yfov: float = math.radians(60.0)
    ymag: float = 1.0
    znear: float = 0.1
    zfar: float = 100.0

    @property
    def is_ortho(self) -> bool:
        return self.kind == "orthographic"

    @property
    def view(self) -> np.ndarray:
        """Eye-from-world matrix."""
        return np.linalg.inv(self.pose)

    def projection(self, aspect: float) -> np.ndarray:
        """OpenGL clip-from-eye matrix for a viewport of the given width/height."""
        n, f = self.znear, self.zfar
        m = np.zeros((4, 4))
        if self.is_ortho:
            m[0, 0] = 1.0 / (self.ymag * aspect)
            m[1, 1] = 1.0 / self.ymag
            m[2, 2] = -2.0 / (f - n)
            m[2, 3] = -(f + n) / (f - n)
            m[3, 3] = 1.0
        else:
            t = 1.0 / math.tan(self.yfov / 2.0)
            m[0, 0] = t / aspect
            m[1, 1] = t
            m[2, 2] = (f + n) / (n - f)
            m[2, 3] = 2.0 * f * n / (n - f)
            m[3, 2] = -1.0
        return m


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """World-from-camera pose of a camera at `eye` looking at `target`."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    if abs(np.dot(fwd, up / np.linalg.norm(up))) > 0.999:
        up = np.array([0.0, 0.0, -1.0]) if fwd[1] < 0 else np.array([0.0, 0.0, 1.0])
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, fwd)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, true_up, -fwd, eye
    return pose


def frame_bounds(bounds: np.ndarray, yfov: float = math.radians(60.0), yaw: float = 30.0, pitch: float = 25.0) -> Camera:
    """A perspective camera that sees the whole bounding box, from the front-right, above."""
    lo, hi = np.asarray(bounds, dtype=float)
    centre = (lo + hi) / 2.0
    radius = max(np.linalg.norm(hi - lo) / 2.0, 1e-6)
    dist = radius / math.sin(yfov / 2.0) * 1.05
    y, p = math.radians(yaw), math.radians(pitch)
    offset = np.array([math.sin(y) * math.cos(p), math.sin(p), math.cos(y) * math.cos(p)]) * dist
    return Camera(pose=look_at(centre + offset, centre), yfov=yfov)


def _rotation(axis, degrees) -> np.ndarray:
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    a = math.radians(degrees)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * (k @ k)


def apply_controls(cam: Camera, centre, orbit=(0.0, 0.0), zoom: float = 1.0, fovy: float | None = None) -> Camera:
    """Orbit (yaw about world +Y, then pitch about the camera's right axis) around `centre`,
    zoom toward it by factor `zoom`, and override the vertical field of view (degrees)."""
    if zoom <= 0 or not math.isfinite(zoom):
        raise UserError(f"--zoom must be a positive number, got {zoom}")
    centre = np.asarray(centre, dtype=float)
    pose = cam.pose.copy()
    yaw, pitch = orbit
    if yaw or pitch:
        right = pose[:3, 0]
        rot = _rotation((0, 1, 0), yaw) @ _rotation(right, -pitch)
        pose[:3, :3] = rot @ pose[:3, :3]
        pose[:3, 3] = centre + rot @ (pose[:3, 3] - centre)
    out = replace(cam, pose=pose)
    if zoom != 1.0:
        if cam.is_ortho:
            out = replace(out, ymag=cam.ymag / zoom)
        else:
            p2 = out.pose.copy()
            p2[:3, 3] = centre + (p2[:3, 3] - centre) / zoom
            out = replace(out, pose=p2)
    if fovy is not None:
        if not (0.0 < fovy < 180.0):
            raise UserError(f"--fovy must be in (0, 180) degrees, got {fovy}")
        if cam.is_ortho:
            raise UserError("--fovy applies to perspective cameras; this scene's camera is orthographic")
        out = replace(out, yfov=math.radians(fovy))
    return out


def widened(cam: Camera, height: int, padded_height: int) -> Camera:
    """The camera that renders a `height`-pixel image `padded_height` pixels tall, the extra
    rows split evenly above and below (a guard band): the field of view grows so that the
    pixels of the original image keep their rays. The width follows from the aspect of the
    padded image, so the columns are widened alike."""
    k = padded_height / height
    if cam.is_ortho:
        return replace(cam, ymag=cam.ymag * k)
    return replace(cam, yfov=2.0 * math.atan(math.tan(cam.yfov / 2.0) * k))


def fit_clip_planes(cam: Camera, bounds) -> Camera:
    """Near and far planes from the bounding box corners in eye space."""
    lo, hi = np.asarray(bounds, dtype=float)
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    depth = -(cam.view @ corners.T)[2]
    far = float(depth.max())
    diag = float(np.linalg.norm(hi - lo))
    if far <= 0:
        raise UserError("the scene is entirely behind the camera")
    far = far * 1.01 + 1e-3 * diag
    if cam.is_ortho:
        near = max(float(depth.min()) - 1e-3 * diag, 1e-4 * diag)
    else:
        near = max(float(depth.min()) * 0.99, far * 1e-3)
    return replace(cam, znear=near, zfar=far)


def grid_projection(projection: np.ndarray, size, grid) -> np.ndarray:
    """`projection`, made for a `size` (w, h) image, for a draw at `grid` = ((w + 1) // 2,
    (h + 1) // 2) texels (a half-res AO's G-buffer): scaled and shifted in clip space so that
    texel c's centre is on pixel 2c's centre of the full-size image (a quarter-texel shift),
    i.e. texel c sees what full-size pixel 2c sees."""
    (w, h), (gw, gh) = size, grid
    sx, sy = w / (2.0 * gw), h / (2.0 * gh)
    m = np.eye(4)
    m[0, 0], m[0, 3] = sx, sx + 0.5 / gw - 1.0
    m[1, 1], m[1, 3] = sy, sy + 0.5 / gh - 1.0
    return m @ np.asarray(projection, dtype=np.float64)
