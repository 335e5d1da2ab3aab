"""Support surfaces: the convex-hull shortcut gives the same polygon as the full hull, the
compiled passes are their NumPy references, and a surface partly under another keeps the
objects standing on it but not the higher one's slab and support."""
import numpy as np
import pytest
from scipy.spatial import ConvexHull

import reference
from pr2_perception.cloud import Cloud
from pr2_perception.support import (_extremes, _hull_candidates, _mark_below, _mark_standing, _outside_or_on, _patch_cells,
                                    _surface,
                                    _xy_covariance, find_surfaces, points_above, without_object_tops)
from pr2_perception.synthetic import box_surface, plane_grid


def _shapes():
    rng = np.random.default_rng(7)
    yield "rectangle", rng.random((20000, 2)) * (0.54, 0.914)
    angle, radius = rng.random(5000) * 2 * np.pi, np.sqrt(rng.random(5000)) * 0.3
    yield "disc", np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    yield "gaussian", rng.normal(size=(5000, 2)) * (0.2, 0.05)
    # A 5 mm grid, as voxel centres are: many points exactly on the hull's edges.
    grid = np.stack(np.meshgrid(np.arange(60), np.arange(40)), -1).reshape(-1, 2) * 0.005
    yield "grid", grid + (0.33, -0.1)
    yield "rotated grid", grid @ np.array([[0.8, -0.6], [0.6, 0.8]])


@pytest.mark.parametrize("name,xy", list(_shapes()), ids=[name for name, _ in _shapes()])
def test_hull_candidates_keep_every_hull_vertex(name, xy):
    candidates = _hull_candidates(xy)
    assert len(candidates) < len(xy) / 4  # the shortcut does drop most points
    full, reduced = ConvexHull(xy), ConvexHull(candidates)
    assert np.array_equal(reduced.equations, full.equations)
    assert reduced.volume == full.volume


def test_surface_polygon_is_the_full_hull():
    rng = np.random.default_rng(8)
    xyz = np.column_stack([rng.random((8000, 2)) * 0.4, np.full(8000, 0.61)]).astype(np.float32)
    surface = _surface(np.array([0.0, 0.0, 1.0, -0.61]), xyz, min_width=0.01)
    full = ConvexHull(xyz[:, :2].astype(np.float64))
    assert np.array_equal(surface.edges, full.equations) and surface.area == full.volume


def test_xy_covariance_is_numpys():
    xyz = np.random.default_rng(12).normal([0.6, 0.0, 0.61], [0.2, 0.3, 0.01], (20000, 3)).astype(np.float32)
    np.testing.assert_allclose(_xy_covariance(xyz), reference.xy_covariance(xyz),
                               rtol=1e-10, atol=1e-14)


def _polygon_and_points(seed, n=20000):
    """The edge rows of a random table-sized polygon, and points around it: uniform ones,
    the polygon's own vertices (on two edges each) and points on its edges' midpoints."""
    rng = np.random.default_rng(seed)
    hull = ConvexHull(rng.random((30, 2)) * (0.54, 0.9) + (0.33, -0.45))
    corners = hull.points[hull.vertices]
    xy = np.vstack([rng.random((n, 2)) * (0.8, 1.3) + (0.2, -0.65), corners,
                    (corners + np.roll(corners, 1, axis=0)) / 2])
    return hull.equations, xy, rng


@pytest.mark.parametrize("margin", [-1e-9, 0.0, 0.02])
def test_hull_candidate_mask_is_numpys(margin):
    edges, xy, _ = _polygon_and_points(13)
    found = _outside_or_on(xy, edges, margin)
    assert np.array_equal(found, reference.outside_or_on(xy, edges, margin))
    assert 0 < found.sum() < len(xy)


def test_patch_cells_are_numpys():
    # Float32 points as the voxel grid gives them, some exactly on cell edges and below zero;
    # float64 ones; a single point.
    rng = np.random.default_rng(15)
    xyz = rng.uniform([-1.2, -0.8, 0.0], [2.0, 1.5, 0.7], (20000, 3)).astype(np.float32)
    xyz[:500, :2] = np.round(xyz[:500, :2] * 100) / 100
    for points in (xyz, xyz.astype(np.float64), xyz[:1]):
        for cell in (0.01, 0.04):
            got = _patch_cells(points, points.dtype.type(cell))
            want = reference.patch_cells(points, points.dtype.type(cell))
            assert np.array_equal(got[0], want[0]) and got[1:] == want[1:]
    assert _patch_cells(xyz, np.float32(0.01))[1:] == (321, 231)  # 3.2 m by 2.3 m of 1 cm


def test_extreme_points_are_numpys_first_ones():
    # A grid: every direction's extreme is reached by several points (ties go to the first).
    _, xy, rng = _polygon_and_points(14)
    grid = np.round(xy * 20) / 20
    for points in (xy, grid[rng.permutation(len(grid))], xy[:1]):
        assert np.array_equal(_extremes(points), reference.extremes(points))


def _tilted_plane_and_points(seed: int, z_range):
    """A polygon's edges, points over it with heights in ``z_range`` (float32), a slightly
    tilted plane at 0.61 m, and the generator."""
    edges, xy, rng = _polygon_and_points(seed)
    normal = np.array([0.01, -0.02, 1.0]) / np.linalg.norm([0.01, -0.02, 1.0])
    plane = np.append(normal, -0.61 * normal[2])
    return edges, np.column_stack([xy, rng.uniform(*z_range, len(xy))]).astype(np.float32), plane, rng


@pytest.mark.parametrize("edge_margin", [0.0, 0.015])
def test_standing_point_marks_are_numpys(edge_margin):
    edges, xyz, plane, rng = _tilted_plane_and_points(14, (0.55, 1.1))
    keep = rng.random(len(xyz)) < 0.05  # points another surface already claimed stay kept
    found = keep.copy()
    _mark_standing(xyz, plane, edges, 0.01, 0.4, edge_margin, found)
    expected = reference.mark_standing(xyz, plane, edges, 0.01, 0.4, edge_margin, keep)
    assert np.array_equal(found, expected)
    assert keep.sum() < found.sum() < len(xyz)


@pytest.mark.parametrize("edge_margin", [0.0, 0.015])
def test_marks_of_points_below_a_surface_are_numpys(edge_margin):
    edges, xyz, plane, rng = _tilted_plane_and_points(15, (0.4, 0.7))
    # Marks another surface left: some points already under one, some depths already set.
    under = rng.random(len(xyz)) < 0.05
    depth = np.where(rng.random(len(xyz)) < 0.1, rng.uniform(0.0, 0.2, len(xyz)), np.inf)
    want_under, want_depth = reference.mark_below(xyz, plane, edges, 0.01, edge_margin, under, depth)
    found_under, found_depth = under.copy(), depth.copy()
    _mark_below(xyz, plane, edges, 0.01, edge_margin, found_under, found_depth)
    assert np.array_equal(found_under, want_under) and np.array_equal(found_depth, want_depth)
    assert under.sum() < found_under.sum() < len(xyz)
    assert np.isfinite(depth).sum() < np.isfinite(found_depth).sum() < len(xyz)


def _wall(x_range, y: float, z_range, spacing: float) -> np.ndarray:
    """A vertical grid of points across x at ``y``."""
    xs = np.arange(x_range[0], x_range[1] + spacing / 2, spacing)
    zs = np.arange(z_range[0], z_range[1] + spacing / 2, spacing)
    gx, gz = np.meshgrid(xs, zs, indexing="ij")
    return np.column_stack([gx.ravel(), np.full(gx.size, y), gz.ravel()])


def _overhang_scene():
    """A shelf under an overhang, as a 5 mm grid of named parts: a lower step (z 0.55,
    y 0.5 .. 1.0), an upper slab over its far half (top 0.825, 5 cm thick, from y 0.75) with
    the near strip of its underside, the face of a support set back under it (y 0.90), a
    box standing partly under the slab, a box on the slab, and a tall box just in front of
    the slab's face, its top above the slab's underside."""
    spacing = 0.005
    parts = {
        "lower": plane_grid((-0.5, 0.5), (0.5, 1.0), 0.55, spacing).xyz,
        "slab": box_surface((0.0, 1.0, 0.80), (1.0, 0.5, 0.05), spacing).xyz,
        "underside": plane_grid((-0.5, 0.5), (0.755, 0.78), 0.775, spacing).xyz,
        "support": _wall((-0.5, 0.5), 0.90, (0.555, 0.77), spacing),
        "under": box_surface((-0.2, 0.78, 0.625), (0.15, 0.16, 0.15), spacing).xyz,
        "on_top": box_surface((0.2, 1.0, 0.885), (0.05, 0.05, 0.12), spacing).xyz,
        "tall": box_surface((0.2, 0.69, 0.6675), (0.1, 0.1, 0.235), spacing).xyz,
    }
    names = list(parts)
    part = np.concatenate([np.full(len(parts[n]), i) for i, n in enumerate(names)])
    xyz = np.concatenate(list(parts.values())).astype(np.float32)
    return Cloud(xyz, np.zeros(xyz.shape, np.uint8)), part, names


def test_objects_under_an_overhang_are_kept_and_the_slab_and_its_support_are_not():
    cloud, part, names = _overhang_scene()
    surfaces, on_surface, _ = find_surfaces(cloud, 0.01, 200, max_angle_deg=20.0, min_points=2000,
                                            patch_gap=0.01)
    assert sorted(round(s.height, 3) for s in surfaces) == [0.55, 0.825]
    # The shelf under the slab is the lower step's: one surface, its polygon reaching under.
    lower = min(surfaces, key=lambda s: s.height)
    assert (lower.edges @ [0.0, 0.85, 1.0] <= 0).all() and lower.area == pytest.approx(0.5)
    kept = points_above(cloud, surfaces, min_height=0.01, max_height=0.4, edge_margin=0.015,
                        on_surface=on_surface)
    of = {name: part == i for i, name in enumerate(names)}
    z, y = cloud.xyz[:, 2], cloud.xyz[:, 1]
    # The slab (top, faces, underside) and the support are table.
    for name in ("lower", "slab", "underside", "support"):
        assert not kept[of[name]].any(), name
    # The box partly under the slab is kept whole, its part under the slab too.
    standing = of["under"] & (z > 0.565)  # above the lower plane's inliers
    assert kept[standing].all() and (standing & (y > 0.76)).sum() > 500
    assert kept[of["on_top"] & (z > 0.84)].all()
    # The tall box loses the strip against the slab's face (within the margin of its edge),
    # linked to the face.
    tall = of["tall"] & (z > 0.565)
    assert kept[tall & (y < 0.734)].all() and not kept[tall & (y > 0.736)].any()
    assert not (kept & ~(of["under"] | of["on_top"] | of["tall"])).any()
    # Without a margin there is no overhang test: the slab's face and support stay.
    plain = points_above(cloud, surfaces, min_height=0.01, max_height=0.4, edge_margin=0.0,
                         on_surface=on_surface)
    assert plain[of["support"]].any() and plain[of["slab"]].any()


def test_one_surface_keeps_what_stands_on_it_with_or_without_its_points_given():
    """With one surface nothing is under another: the standing points are those of the
    polygon test alone, and its own points are not among them."""
    cloud, part, names = _overhang_scene()
    lower = cloud.select(part == names.index("lower"))
    box = box_surface((0.0, 0.7, 0.6), (0.1, 0.1, 0.1), 0.005)
    scene = Cloud.concatenate([lower, box])
    surfaces, on_surface, _ = find_surfaces(scene, 0.01, 200, max_angle_deg=20.0, min_points=2000,
                                            patch_gap=0.01)
    assert len(surfaces) == 1
    options = dict(min_height=0.01, max_height=0.4, edge_margin=0.015)
    kept = points_above(scene, surfaces, **options)
    assert np.array_equal(kept, points_above(scene, surfaces, **options, on_surface=on_surface))
    assert np.array_equal(kept, np.r_[np.zeros(len(lower), bool), box.xyz[:, 2] > 0.5625])


def test_a_flat_object_whose_top_is_found_as_a_plate_stays_an_object():
    """A box lying flat (30 x 25 cm, 4 cm high) on a table: its top has enough points to be
    found as a surface, but it lies wholly inside the table's outline just above it, so it is
    an object's top. The whole box stands on the table; the upper slab of the overhang scene,
    which reaches past the step under it, stays a surface."""
    table = plane_grid((-0.5, 0.5), (-0.4, 0.4), 0.60, 0.005)
    box = box_surface((0.1, 0.0, 0.62), (0.30, 0.25, 0.04), 0.005)
    scene = Cloud.concatenate([table, box])
    surfaces, on_surface, _ = find_surfaces(scene, 0.005, 200, max_angle_deg=20.0, min_points=2000,
                                            patch_gap=0.01)
    assert sorted(round(s.height, 3) for s in surfaces) == [0.6, 0.64]
    supports, on_support = without_object_tops(scene, surfaces, on_surface, max_height=0.4,
                                               distance_threshold=0.005)
    assert [round(s.height, 3) for s in supports] == [0.6]
    kept = points_above(scene, supports, min_height=0.01, max_height=0.4, edge_margin=0.015,
                        on_surface=on_support)
    assert np.array_equal(kept, np.r_[np.zeros(len(table), bool), box.xyz[:, 2] > 0.6125])

    cloud, part, names = _overhang_scene()
    surfaces, on_surface, _ = find_surfaces(cloud, 0.01, 200, max_angle_deg=20.0, min_points=2000,
                                            patch_gap=0.01)
    supports, on_support = without_object_tops(cloud, surfaces, on_surface, max_height=0.4,
                                               distance_threshold=0.01)
    assert len(supports) == 2 and np.array_equal(on_support, on_surface)
