"""Which clusters of a view another cluster may partly hide from the camera."""
import numpy as np
import pytest

import reference
from pr2_perception.occlusion import CameraImage, _occluded_kernel, cut_by_image_edge, occluded

CAMERA = (0.0, 0.0, 1.4)  # above and in front of the table, as the PR2's head camera


def _box(centre, size, leaf=0.005):
    """The points of a box's visible faces on a leaf grid (a voxelised cluster)."""
    axes = [np.arange(-s / 2, s / 2 + 1e-9, leaf) for s in size]
    x, y, z = np.meshgrid(*axes, indexing="ij")
    grid = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    on_face = (np.isclose(np.abs(grid), np.asarray(size) / 2, atol=leaf / 2)).any(axis=1)
    return grid[on_face] + centre


def test_a_box_behind_a_taller_one_is_occluded_and_the_front_one_is_not():
    front = _box((0.50, 0.0, 0.70), (0.06, 0.10, 0.18))
    behind = _box((0.62, 0.0, 0.66), (0.06, 0.10, 0.10))  # 6 cm behind it, lower
    aside = _box((0.50, 0.30, 0.66), (0.06, 0.06, 0.10))  # beside the front one, in the open
    assert occluded([front, behind, aside], CAMERA).tolist() == [False, True, False]
    # Without the front box nothing hides anything.
    assert occluded([behind, aside], CAMERA).tolist() == [False, False]
    # Testing some clusters only: the others still hide them, and come out False.
    views = [front, behind, aside]
    assert occluded(views, CAMERA, only=np.array([False, True, False])).tolist() \
        == [False, True, False]
    assert not occluded(views, CAMERA, only=np.array([True, False, True])).any()
    with pytest.raises(ValueError, match=r"only must be an \(3,\) bool array"):
        occluded(views, CAMERA, only=np.array([0, 1, 0]))


def test_a_lone_cluster_is_never_occluded_and_a_bad_viewpoint_is_refused():
    box = _box((0.5, 0.0, 0.66), (0.06, 0.06, 0.10))
    assert occluded([box], CAMERA).tolist() == [False]
    assert occluded([], CAMERA).shape == (0,)
    with pytest.raises(ValueError, match="viewpoint must be a finite 3-vector"):
        occluded([box, box + 0.3], (0.0, np.nan, 1.0))


def test_the_kernel_flags_what_the_kd_tree_reference_does_on_random_tables():
    # Random tables of 2-8 boxes seen from random heads: each cluster's flag as the
    # reference's nearest-ray query gives it, for the clusters tested.
    rng = np.random.default_rng(7)
    flags = []
    for _ in range(40):
        boxes = []
        for _ in range(rng.integers(2, 9)):
            size = rng.uniform(0.03, 0.2, 3)
            centre = (rng.uniform(0.35, 0.85), rng.uniform(-0.4, 0.4), 0.61 + size[2] / 2)
            points = _box(centre, size)
            boxes.append(points + rng.normal(0.0, 0.002, points.shape))
        camera = np.array([rng.uniform(-0.3, 0.2), rng.uniform(-0.3, 0.3), rng.uniform(1.0, 1.6)])
        rays = np.concatenate(boxes) - camera
        ranges = np.linalg.norm(rays, axis=1)
        starts = np.concatenate([[0], np.cumsum([len(b) for b in boxes])])
        tested = rng.random(len(boxes)) < 0.7
        args = (rays / ranges[:, None], ranges, starts, tested, 0.02)
        found = _occluded_kernel(*args)
        assert found.tolist() == reference.occluded(*args).tolist()
        assert found.tolist() == occluded(boxes, camera, only=tested).tolist()
        flags.extend(found[tested])
    # Both outcomes are common in these scenes, so the comparison means something.
    assert 0.2 < np.mean(flags) < 0.8


def _head_image(width=640, height=480, hfov=1.02, pitch=0.75):
    """A Kinect-type image from CAMERA, looking along +x and ``pitch`` rad down."""
    focal = (width / 2) / np.tan(hfov / 2)
    right = np.array([0.0, -1.0, 0.0])
    down = np.array([-np.sin(pitch), 0.0, -np.cos(pitch)])
    forward = np.array([np.cos(pitch), 0.0, -np.sin(pitch)])
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = np.column_stack([right, down, forward]), CAMERA
    return CameraImage(width, height, focal, focal, (width - 1) / 2, (height - 1) / 2, pose)


def test_a_box_the_image_s_edge_cuts_is_flagged_and_one_inside_the_view_is_not():
    image = _head_image()
    # Where the view's right side (-y) crosses the table top, 0.7 m ahead.
    centre = np.array([0.7, 0.0, 0.66])
    depth = (centre - CAMERA) @ image.pose[:3, 2]
    edge_y = -(image.width / 2) / image.fx * depth  # the right border (optical x is -y) there
    assert image.border_distances(centre[None])[0] > 0.2  # the table's middle is well inside
    across = _box((0.7, edge_y, 0.66), (0.06, 0.10, 0.10))
    seen = across[image.border_distances(across) >= 0]  # the part in the image, as a camera gets it
    assert 0 < len(seen) < len(across)
    inside = _box((0.7, edge_y + 0.12, 0.66), (0.06, 0.10, 0.10))  # 7 cm in from the border
    near = _box((0.7, edge_y + 0.06, 0.66), (0.06, 0.10, 0.10))  # its side 1 cm from the border
    middle = _box(centre, (0.06, 0.10, 0.10))
    behind = _box((-0.5, 0.0, 0.66), (0.06, 0.06, 0.10))  # behind the camera: not in its image
    views = [seen, inside, near, middle, behind]
    assert cut_by_image_edge(views, image).tolist() == [True, False, True, False, True]
    assert cut_by_image_edge(views, image, only=np.array([False, True, True, True, False])).tolist() \
        == [False, False, True, False, False]
    assert cut_by_image_edge([], image).shape == (0,)


def test_a_camera_image_that_cannot_be_one_is_refused_in_one_line():
    pose = np.eye(4)
    with pytest.raises(ValueError, match="fx must be a finite number > 0, got 0.0"):
        CameraImage.from_k(640, 480, [0, 0, 320, 0, 525, 240, 0, 0, 1], pose)
    with pytest.raises(ValueError, match="width must be a whole number of pixels >= 1, got 0"):
        CameraImage(0, 480, 525.0, 525.0, 320.0, 240.0, pose)
    with pytest.raises(ValueError, match="K must have 9 numbers"):
        CameraImage.from_k(640, 480, [525, 525, 320, 240], pose)
    skewed = np.eye(4)
    skewed[0, 1] = 0.5
    with pytest.raises(ValueError, match="pose must be a rigid transform"):
        CameraImage(640, 480, 525.0, 525.0, 320.0, 240.0, skewed)
    image = CameraImage.from_k(640, 480, [525, 0, 319.5, 0, 525, 239.5, 0, 0, 1], pose)
    assert (image.fx, image.fy, image.cx, image.cy) == (525.0, 525.0, 319.5, 239.5)
