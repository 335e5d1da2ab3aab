"""The object catalogue: reference sizes, label-like textures with the reference colour
shares, user-added mesh objects and catalogues spanning several folders."""
import os

import numpy as np
import pytest
from PIL import Image

from pr2_sim.objects import load_catalogue, load_object
from pr2_sim.textures import colour_shares, paint_texture, texture_seed

from catalogue_fixtures import make_mesh_catalogue

REFERENCE = {  # name: (mass, box size) from the facts
    "biscuits": (0.10, (0.19, 0.06, 0.15)), "book": (0.08, (0.13, 0.02, 0.206)),
    "eraser": (0.10, (0.135, 0.06, 0.05)), "glue": (0.08, (0.054, 0.032, 0.133)),
    "snacks": (0.08, (0.165, 0.06, 0.235)), "soap": (0.08, (0.14, 0.065, 0.10)),
    "soap2": (0.08, (0.065, 0.04, 0.105)), "sticky_notes": (0.08, (0.043, 0.055, 0.12)),
}
DOMINANT = {  # name: (rgb, share) of the dominant colour, from the facts
    "biscuits": ((32, 96, 224), 0.64), "book": ((160, 224, 32), 0.45),
    "eraser": ((32, 32, 96), 0.41), "snacks": ((160, 32, 32), 0.67),
    "soap2": ((96, 32, 32), 0.38), "sticky_notes": ((224, 224, 32), 0.66),
    "soda_can": ((32, 160, 224), 0.99),
}


@pytest.fixture(scope="module")
def catalogue():
    return load_catalogue()


def test_catalogue_holds_the_task_objects(catalogue):
    assert set(catalogue) == set(REFERENCE) | {"soda_can"}
    for name, (mass, size) in REFERENCE.items():
        assert catalogue[name].shape == "box"
        assert catalogue[name].mass == pytest.approx(mass)
        assert catalogue[name].size == pytest.approx(size)
    can = catalogue["soda_can"]
    assert can.shape == "cylinder" and can.radius == pytest.approx(0.033)
    assert can.mass == pytest.approx(0.39)


def test_textures_have_the_listed_colour_shares(catalogue):
    for model in catalogue.values():
        image = np.asarray(Image.open(model.texture).convert("RGB"))
        shares = colour_shares(image, model.colours)
        assert shares == pytest.approx([c.share for c in model.colours], abs=0.005), model.name
        assert sum(c.share for c in model.colours) == pytest.approx(1.0)


def test_dominant_colours_match_the_facts(catalogue):
    for name, (rgb, share) in DOMINANT.items():
        first = catalogue[name].colours[0]
        assert first.rgb == rgb and first.share == pytest.approx(share)


def test_textures_are_patterns_not_flat_colours(catalogue):
    for model in catalogue.values():
        if model.name == "soda_can":
            continue
        image = np.asarray(Image.open(model.texture).convert("RGB")).astype(int)
        # Lots of colour edges between neighbouring texels: print, not paint.
        edges = (np.abs(np.diff(image, axis=1)).sum(axis=2) > 60).mean()
        assert edges > 0.005, model.name


def test_committed_textures_are_what_the_generator_paints(catalogue):
    for model in catalogue.values():
        painted = paint_texture(model.colours, texture_seed(model.name))
        assert np.array_equal(painted, np.asarray(Image.open(model.texture).convert("RGB"))), model.name


def test_hard_pairs_share_colours(catalogue):
    def names(obj):
        return {c.name for c in catalogue[obj].colours}
    assert {"white", "red"} <= names("soap") & names("soap2")
    assert "white" in names("glue") & names("soap2")


def test_mesh_object_folder_loads(tmp_path):
    catalogue = make_mesh_catalogue(tmp_path)
    dice = catalogue["dice"]
    assert dice.shape == "mesh" and dice.mesh_file.name == "dice.obj"
    assert dice.size == pytest.approx((0.06, 0.06, 0.06))
    assert dice.bottom_z == pytest.approx(0.0) and dice.top_z == pytest.approx(0.06)


def test_invalid_object_folder_names_the_problem(tmp_path):
    folder = tmp_path / "broken"
    folder.mkdir()
    (folder / "object.yaml").write_text("mass: 0.1\nshape: {type: pyramid}\n")
    with pytest.raises(ValueError, match="broken.*shape.type"):
        load_object(folder)


# --------------------------------------------------------------------------- several folders

def test_catalogue_spans_folders_in_order(tmp_path):
    from pr2_sim.data_dirs import package_objects_dir

    make_mesh_catalogue(tmp_path)
    catalogue = load_catalogue([package_objects_dir(), tmp_path])
    assert list(catalogue)[-1] == "dice"  # the package's objects first
    assert set(catalogue) == set(REFERENCE) | {"soda_can", "dice"}
    assert catalogue["dice"].folder == (tmp_path / "dice").resolve()
    # The same as one search-path string; a folder named twice is read once.
    joined = os.pathsep.join([str(package_objects_dir()), str(tmp_path), str(tmp_path)])
    assert list(load_catalogue(joined)) == list(catalogue)


def test_same_name_in_two_folders_is_an_error_naming_both(tmp_path):
    from pr2_sim.data_dirs import package_objects_dir

    mine = tmp_path / "mine"
    (mine / "my_soap").mkdir(parents=True)
    (mine / "my_soap" / "object.yaml").write_text(
        "name: soap\nmass: 0.1\nshape: {type: box, size: [0.1, 0.05, 0.05]}\n")
    with pytest.raises(ValueError) as error:
        load_catalogue([package_objects_dir(), mine])
    message = str(error.value)
    assert "'soap'" in message and str(package_objects_dir()) in message and str(mine) in message


def test_missing_catalogue_folder_is_named(tmp_path):
    with pytest.raises(ValueError, match="not found: .*nowhere"):
        load_catalogue([tmp_path, tmp_path / "nowhere"])


def test_environment_variable_adds_folders_after_the_package(tmp_path, monkeypatch):
    first, second = tmp_path / "a", tmp_path / "b"
    first.mkdir()
    second.mkdir()
    make_mesh_catalogue(first)
    (second / "pebble").mkdir()
    (second / "pebble" / "object.yaml").write_text(
        "mass: 0.02\nshape: {type: cylinder, radius: 0.02, height: 0.02}\n")
    monkeypatch.setenv("PR2_SIM_OBJECTS_DIR", os.pathsep.join([str(first), "", str(second)]))
    catalogue = load_catalogue()
    assert list(catalogue)[-2:] == ["dice", "pebble"]
    assert "soap" in catalogue


def test_capture_features_models_dir_adds_to_the_catalogue_like_the_sim(tmp_path):
    from pr2_tools.ground_truth import select_catalogue
    from pr2_sim.sim_node import build_simulator

    make_mesh_catalogue(tmp_path)
    trained = select_catalogue([str(tmp_path)], None)
    assert set(trained) == set(REFERENCE) | {"soda_can", "dice"}
    sim = build_simulator("random", seed=1, n_objects=len(trained), width=64, height=36,
                          shadows=False, objects_dirs=[str(tmp_path)])
    try:
        assert set(sim.catalogue) == set(trained)
        assert sorted(sim.object_names) == sorted(trained)
    finally:
        sim.close()
