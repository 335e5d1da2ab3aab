"""The shipped params files (config/*.yaml) against the parameters the nodes declare.

Each file is given to a node of the section's name with `--params-file`, as a user
would, and declared with the node's own specs, so rcl's YAML parser, the
descriptors' types and ranges and the pipeline's own checks all judge it. A key that
no node declares (a typo, which ROS would silently ignore) is a problem too.
"""
import re

import pytest
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_dict_from_yaml_file

from pr2_pick_place.nodes import mover_node
from pr2_perception.paths import config_dir
from pr2_perception.pipeline import NODE_NAMES
from pr2_perception.ros.params import ParameterError, core_parameters, declare_all
from pr2_sim import sim_node

pytestmark = pytest.mark.dds
NODES = {**{name: core_parameters(name) for name in NODE_NAMES},
         "mover_node": (mover_node.PARAMETERS, dict),
         "tabletop_sim": (sim_node.PARAMETERS, dict)}
TASK = config_dir("pr2_pick_place")
# Not pr2_sim's config/scenes: scene files are no params files.
SHIPPED = sorted([*config_dir().glob("*.yaml"), *TASK.glob("*.yaml")])


def names(node):
    return {spec.name for spec in NODES[node][0]}


def keys(path, section):
    """The parameter names a params file gives a section, nested keys joined with dots."""
    return set(parameter_dict_from_yaml_file(str(path), target_nodes=[section]))


def problems(ros, path) -> list[str]:
    """Everything wrong with a params file, one line each; [] when it is fine."""
    found = []
    for section in yaml.safe_load(path.read_text()):
        node_name = str(section).rstrip("/").split("/")[-1]
        if node_name not in NODES:
            found.append(f"{path.name}: section {section!r} is none of our nodes ({', '.join(NODES)})")
            continue
        specs, build = NODES[node_name]
        found += [f"{path.name}: {node_name} has no parameter {key!r}"
                  for key in sorted(keys(path, section) - names(node_name))]
        node = Node(node_name, context=ros.context, cli_args=["--ros-args", "--params-file", str(path)])
        try:
            declare_all(node, specs, build)
        except ParameterError as error:
            found.append(f"{path.name}: {error}")
        finally:
            node.destroy_node()
    return found


def test_the_config_folders_have_the_expected_files():
    assert [path.relative_to(path.parents[2]).as_posix() for path in SHIPPED] == [
        "pr2_perception/config/perception.yaml", "pr2_perception/config/perception_challenge.yaml",
        "pr2_pick_place/config/dropbox.yaml", "pr2_pick_place/config/dropbox_challenge.yaml",
        "pr2_pick_place/config/mover.yaml", "pr2_pick_place/config/pick_list_1.yaml",
        "pr2_pick_place/config/pick_list_2.yaml", "pr2_pick_place/config/pick_list_3.yaml",
        "pr2_pick_place/config/pick_list_4.yaml"]


@pytest.mark.parametrize("path", SHIPPED, ids=lambda path: path.name)
def test_a_shipped_params_file_matches_the_code(ros, path):
    assert problems(ros, path) == []


def test_the_shipped_files_give_every_parameter():
    perception = config_dir() / "perception.yaml"
    for node in NODE_NAMES:
        assert keys(perception, node) == names(node), node
    settings = keys(TASK / "mover.yaml", "mover_node") | keys(TASK / "dropbox.yaml", "mover_node")
    for number in (1, 2, 3):
        assert settings | keys(TASK / f"pick_list_{number}.yaml", "mover_node") == names("mover_node")


def test_mover_yaml_writes_out_the_code_defaults():
    given = parameter_dict_from_yaml_file(str(TASK / "mover.yaml"), target_nodes=["mover_node"])
    defaults = {spec.name: spec.default for spec in mover_node.PARAMETERS}
    from pr2_perception.ros.params import plain_value  # number lists come back as array.array

    assert {name: plain_value(Parameter.from_parameter_msg(msg).value) for name, msg in given.items()} == {
        name: defaults[name] for name in given}


@pytest.mark.parametrize("section, body, problem", [
    ("filter_node", "voxel_lef: 0.01", "filter_node has no parameter 'voxel_lef'"),
    ("filter_nod", "voxel_leaf: 0.01", "section 'filter_nod' is none of our nodes"),
    ("cluster_node", "cluster_min_size: 30.0",
     "cluster_min_size = 30.0 is not allowed: it must be an integer from 1 to 10000000"),
    ("filter_node", "crop_z: [1.0, 0.6]", "crop_z"),
    ("cluster_node", "cluster_max_size: 10", "cluster_max_size must be >= cluster_min_size"),
    ("mover_node", "stable_frames: 0", "stable_frames = 0 is not allowed"),
    ("mover_node", "pick_list:\n      objects: [soap]\n      group: [red]",
     "mover_node has no parameter 'pick_list.group'"),
    ("mover_node", "dropbox:\n      positions: [0, 1, 2]",
     "dropbox.positions = [0, 1, 2] is not allowed: it must be a list of numbers with a decimal point"),
    ("mover_node", "dropbox:\n      positions: [0.0, 0.71, 0.605, 0.0, -710.0, 0.605]",
     "dropbox.positions = [0.0, 0.71, 0.605, 0.0, -710.0, 0.605] is not allowed: it must be a list of "
     "numbers with a decimal point, each from -100.0 to 100.0"),
    ("tabletop_sim", "width: 8", "width = 8 is not allowed"),
], ids=["typo_key", "typo_node", "wrong_type", "reversed_crop", "cross_check", "out_of_range",
        "typo_nested_key", "integer_positions", "position_range", "sim_range"])
def test_a_mistake_in_a_params_file_is_found(ros, tmp_path, section, body, problem):
    path = tmp_path / "params.yaml"
    path.write_text(f"{section}:\n  ros__parameters:\n    {body}\n")
    found = problems(ros, path)
    assert len(found) == 1 and problem in found[0], found


NUMBERS = {Parameter.Type.INTEGER, Parameter.Type.DOUBLE, Parameter.Type.INTEGER_ARRAY,
           Parameter.Type.DOUBLE_ARRAY}
TIMING = re.compile(r"\d\s*(ms|s)\b|~\s*\d")  # "2 ms", "~25": a measurement, which goes stale


@pytest.mark.parametrize("node", NODES)
def test_every_parameter_is_described_with_its_range_and_no_timings(node):
    for spec in NODES[node][0]:
        assert spec.description, spec.name
        assert not TIMING.search(spec.description), spec.description
        if spec.type in NUMBERS:
            assert spec.low is not None, f"{node}: {spec.name} has no range"
