"""Pictures of what the robot saw: labels on the camera view, and the clusters."""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw
from scipy.spatial.transform import Rotation

from pr2_perception.atomic import write_bytes_atomic


def image_array(msg) -> np.ndarray:
    """An rgb8 sensor_msgs/Image as an (H, W, 3) uint8 array."""
    if msg.encoding != "rgb8":
        raise ValueError(f"expected an rgb8 image, got {msg.encoding}")
    return np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.step)[:, :3 * msg.width] \
        .reshape(msg.height, msg.width, 3).copy()


def project(points: np.ndarray, info, pose) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (N, 2) and depths (N,) of world points, from CameraInfo K and the optical frame's pose."""
    q = pose.pose.orientation
    rotation = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    origin = np.array([pose.pose.position.x, pose.pose.position.y, pose.pose.position.z])
    optical = (np.asarray(points, float) - origin) @ rotation
    k = np.asarray(info.k, float).reshape(3, 3)
    z = optical[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = k[0, 0] * optical[:, 0] / z + k[0, 2]
        v = k[1, 1] * optical[:, 1] / z + k[1, 2]
    return np.stack([u, v], axis=1), z


def draw_labels(rgb: np.ndarray, detections, info, pose) -> Image.Image:
    """The camera view with each detection's label and confidence at its centroid."""
    picture = Image.fromarray(rgb)
    draw = ImageDraw.Draw(picture)
    for obj in detections.objects:
        pixels, z = project(np.array([[obj.centroid.x, obj.centroid.y, obj.centroid.z + 0.08]]), info, pose)
        u, v = pixels[0]
        if z[0] <= 0:
            continue
        text = f"{obj.label} {obj.confidence:.2f}"
        box = draw.textbbox((u, v), text, anchor="mb")
        draw.rectangle((box[0] - 3, box[1] - 2, box[2] + 3, box[3] + 2), fill=(0, 0, 0))
        draw.text((u, v), text, fill=(255, 255, 255), anchor="mb")
    return picture


def draw_clusters(rgb: np.ndarray, clusters, info, pose) -> Image.Image:
    """The clusters' own colours painted over a dimmed camera view."""
    canvas = (rgb.astype(np.float32) * 0.35).astype(np.uint8)
    pixels, z = project(clusters.xyz, info, pose)
    h, w, _ = canvas.shape
    u, v = np.round(pixels[:, 0]).astype(int), np.round(pixels[:, 1]).astype(int)
    inside = (z > 0) & (u >= 0) & (u < w - 1) & (v >= 0) & (v < h - 1)
    for du in (0, 1):  # 2x2 dots: the 5 mm voxel cloud is sparser than the pixels
        for dv in (0, 1):
            canvas[v[inside] + dv, u[inside] + du] = clusters.rgb[inside]
    return Image.fromarray(canvas)


def save_png_atomic(picture: Image.Image, path: Path) -> None:
    """``picture`` as a PNG at ``path``, whole or not at all: a viewer may open the picture
    while it is written."""
    buffer = io.BytesIO()
    picture.save(buffer, format="PNG")
    write_bytes_atomic(path, buffer.getvalue())
