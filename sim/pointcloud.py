"""Point clouds of the target object in the robot base frame, as a segmented depth camera sees it.

Two sources, same output — an (N, 3) float32 array in the robot BASE frame, N fixed by
resampling:

- `geometric_point_cloud`: sample the object's surface mesh, keep what a camera at
  `CameraSpec` could see (back-face culling plus self-occlusion via a z-buffer over the sampled
  points), perturb each point along its camera ray with depth-dependent noise. No renderer
  needed, so it works in every session worker.
- `rendered_point_cloud`: unproject a rendered depth camera's pixels that the segmentation
  labels as the object (needs a render device; `Workcell(camera=True)`).

This module imports only numpy/scipy/trimesh so policies and tests can use it without ManiSkill.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from sim.errors import SimError


class PointCloudError(SimError):
    """No point of the object is visible (or the input images are malformed)."""


@dataclass(frozen=True)
class CameraSpec:
    """A pinhole depth camera looking from `eye` at `target` (world frame, +z up)."""

    eye: tuple[float, float, float] = (0.35, 0.0, 0.55)
    target: tuple[float, float, float] = (-0.15, 0.0, 0.05)
    width: int = 128
    height: int = 128
    fov_y: float = 1.0  # rad, vertical field of view
    near: float = 0.01
    far: float = 10.0

    def rotation(self) -> np.ndarray:
        """World-from-camera rotation in SAPIEN's camera convention (x forward, y left, z up)."""
        forward = np.asarray(self.target, float) - np.asarray(self.eye, float)
        norm = np.linalg.norm(forward)
        if norm < 1e-9:
            raise SimError("camera eye and target coincide")
        forward /= norm
        up_hint = np.array([0.0, 0.0, 1.0]) if abs(forward[2]) < 0.99 else np.array([1.0, 0, 0])
        left = np.cross(up_hint, forward)
        left /= np.linalg.norm(left)
        up = np.cross(forward, left)
        return np.stack([forward, left, up], axis=1)

    def look_at_quaternion(self) -> np.ndarray:
        """wxyz quaternion of `rotation()` (what a SAPIEN camera pose takes)."""
        x, y, z, w = Rotation.from_matrix(self.rotation()).as_quat()
        return np.array([w, x, y, z])

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (square pixels)."""
        return (self.height / 2.0) / np.tan(self.fov_y / 2.0)


@dataclass(frozen=True)
class DepthNoise:
    """Gaussian depth noise along the camera ray, std = `base` + `quadratic` * depth^2 (m).

    The quadratic term is the usual structured-light/stereo error growth; defaults give about
    2 mm at 0.7 m, in line with a consumer depth camera at close range.
    """

    base: float = 0.001
    quadratic: float = 0.002

    def std(self, depth: np.ndarray) -> np.ndarray:
        """Noise standard deviation (m) at each depth (m)."""
        return self.base + self.quadratic * np.square(depth)


NO_NOISE = DepthNoise(0.0, 0.0)
DEFAULT_CAMERA = CameraSpec()
MAX_CAMERA_JITTER = 0.3  # m: beyond this the camera can end up under the table or facing away


def jittered_camera(camera: CameraSpec, jitter: float, rng: np.random.Generator) -> CameraSpec:
    """`camera` re-mounted: eye moved up to `jitter` (m) along each axis, the point it looks
    at up to `jitter` / 2, uniformly. 0 returns `camera` unchanged."""
    if not 0.0 <= jitter <= MAX_CAMERA_JITTER:
        raise SimError(f"camera_jitter must be in [0, {MAX_CAMERA_JITTER}] m, got {jitter}")
    if jitter == 0.0:
        return camera
    eye = np.asarray(camera.eye, float) + rng.uniform(-jitter, jitter, 3)
    target = np.asarray(camera.target, float) + rng.uniform(-jitter / 2, jitter / 2, 3)
    return replace(camera, eye=_xyz(eye), target=_xyz(target))


def _xyz(v: np.ndarray) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def sample_surface(
    mesh: trimesh.Trimesh, count: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """`count` area-uniform surface points of `mesh` and their outward face normals."""
    areas = mesh.area_faces
    faces = rng.choice(len(areas), size=count, p=areas / areas.sum())
    tri = mesh.triangles[faces]
    # Uniform barycentric sampling (fold the unit square onto the triangle).
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    points = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
    return points, mesh.face_normals[faces]


def visible_mask(
    points_world: np.ndarray,
    normals_world: np.ndarray,
    camera: CameraSpec,
    *,
    zbuffer_resolution: int = 256,
    occlusion_tolerance: float = 0.005,
) -> np.ndarray:
    """Which points a camera at `camera` sees: front-facing, in the frustum, not self-occluded.

    The z-buffer is built from the points themselves on a `zbuffer_resolution` square grid over
    the camera's field of view; a point is occluded when a point in its cell or a neighbouring
    one is more than `occlusion_tolerance` metres closer.
    """
    eye = np.asarray(camera.eye, float)
    rays = points_world - eye
    facing = np.einsum("ij,ij->i", normals_world, rays) < 0.0
    local = rays @ camera.rotation()  # camera frame: x forward, y left, z up
    depth = local[:, 0]
    in_front = (depth > camera.near) & (depth < camera.far)
    safe_depth = np.where(in_front, depth, 1.0)
    f = (zbuffer_resolution / 2.0) / np.tan(camera.fov_y / 2.0)
    col = np.floor(zbuffer_resolution / 2.0 - f * local[:, 1] / safe_depth).astype(np.int64)
    row = np.floor(zbuffer_resolution / 2.0 - f * local[:, 2] / safe_depth).astype(np.int64)
    in_view = in_front & (col >= 0) & (col < zbuffer_resolution) & (row >= 0)
    in_view &= row < zbuffer_resolution
    candidates = facing & in_view
    cell = row * zbuffer_resolution + col
    zbuffer = np.full(zbuffer_resolution * zbuffer_resolution, np.inf)
    np.minimum.at(zbuffer, cell[candidates], depth[candidates])
    # Sampled points leave some cells of a surface empty; without this a far surface would be
    # seen through those holes. Each cell takes the nearest depth of its 3x3 neighbourhood.
    zbuffer = _min_filter_3x3(zbuffer.reshape(zbuffer_resolution, zbuffer_resolution)).ravel()
    visible = np.zeros(len(points_world), dtype=bool)
    visible[candidates] = depth[candidates] <= zbuffer[cell[candidates]] + occlusion_tolerance
    return visible


def _min_filter_3x3(grid: np.ndarray) -> np.ndarray:
    padded = np.pad(grid, 1, constant_values=np.inf)
    rows, cols = grid.shape
    shifted = [padded[i : i + rows, j : j + cols] for i in range(3) for j in range(3)]
    return np.minimum.reduce(shifted)


def add_depth_noise(
    points_world: np.ndarray, camera: CameraSpec, noise: DepthNoise, rng: np.random.Generator
) -> np.ndarray:
    """Move each point along its camera ray by Gaussian depth noise."""
    eye = np.asarray(camera.eye, float)
    rays = points_world - eye
    depth = rays @ camera.rotation()[:, 0]
    noisy_depth = depth + rng.normal(size=len(depth)) * noise.std(depth)
    return eye + rays * (noisy_depth / depth)[:, None]


def resample(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Exactly `n` points: a random subset, or all with random repeats when there are fewer."""
    if len(points) == 0:
        raise PointCloudError("no point of the object is visible from the camera")
    replace = len(points) < n
    index = rng.choice(len(points), size=n, replace=replace)
    if replace:  # keep every real point at least once
        index[: len(points)] = rng.permutation(len(points))
    return points[index]


def to_frame(points_world: np.ndarray, T_frame_world: np.ndarray) -> np.ndarray:
    """Apply a 4x4 homogeneous transform to (N, 3) points."""
    return points_world @ T_frame_world[:3, :3].T + T_frame_world[:3, 3]


def geometric_point_cloud(
    mesh: trimesh.Trimesh,
    T_world_object: np.ndarray,
    T_base_world: np.ndarray,
    n: int,
    rng: np.random.Generator,
    *,
    camera: CameraSpec = DEFAULT_CAMERA,
    noise: DepthNoise = DepthNoise(),
    surface_samples: int = 4096,
) -> np.ndarray:
    """(n, 3) float32 points of `mesh` that `camera` would see, noisy, in the robot base frame."""
    if n <= 0:
        raise PointCloudError(f"point count must be positive, got {n}")
    points, normals = sample_surface(mesh, surface_samples, rng)
    points_world = to_frame(points, T_world_object)
    normals_world = normals @ T_world_object[:3, :3].T
    visible = visible_mask(points_world, normals_world, camera)
    noisy = add_depth_noise(points_world[visible], camera, noise, rng)
    return to_frame(resample(noisy, n, rng), T_base_world).astype(np.float32)


def rendered_point_cloud(
    position_gl: np.ndarray,
    segmentation: np.ndarray,
    object_segment_id: int,
    T_world_camgl: np.ndarray,
    T_base_world: np.ndarray,
    n: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """(n, 3) float32 base-frame points from a rendered camera-frame position image.

    `position_gl` is (H, W, 3+) in the OpenGL camera frame (metres; SAPIEN's "Position" texture),
    `segmentation` (H, W) per-pixel actor ids; pixels with depth 0 (no geometry) are ignored.
    """
    if (position_gl.ndim != 3 or position_gl.shape[2] < 3
            or segmentation.shape != position_gl.shape[:2]):
        raise PointCloudError(
            f"bad camera images: position {position_gl.shape}, segmentation {segmentation.shape}"
        )
    mask = (segmentation == object_segment_id) & (position_gl[..., 2] < 0.0)
    points_cam = position_gl[mask][:, :3].astype(np.float64)
    points_world = to_frame(points_cam, T_world_camgl)
    return to_frame(resample(points_world, n, rng), T_base_world).astype(np.float32)
