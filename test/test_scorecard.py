"""The demo's scorecards without the simulator: per-scene files that outlive runs of other
scenes, and the index rebuilt from whichever of them are in the folder."""
import math

import yaml

from pr2_tools.scorecard import INDEX, SceneScore, rebuild_index, table, write_scene

FIRST_RUN = "2025-03-01 09:00:00+01:00"
SECOND_RUN = "2025-03-02 17:30:00+01:00"


def run(output_dir, scores) -> str:
    """What the demo leaves after a run of `scores`' scenes."""
    for score in scores:
        write_scene(output_dir, score)
    return rebuild_index(output_dir)


def rows(markdown: str) -> dict[int, list[str]]:
    """The table's cells by scene number."""
    cells = ([cell.strip() for cell in line.strip("|").split("|")] for line in markdown.splitlines()
             if line.startswith("|"))
    return {int(row[0]): row for row in cells if row[0].isdigit()}


def test_index_lists_the_union_of_runs_with_each_scenes_latest_numbers(tmp_path):
    # `make demo` (scenes 1, 2, 3) on one machine, then scenes 3 and 4 on another: scene 3's
    # row is replaced, 1 and 2 stay from the first run and say so.
    run(tmp_path, [
        SceneScore(1, total=3, recognised=3, errors_cm=[0.4, 1.2], picks_ok=3, picks=3, arm_contacts=0,
                   perception_ms=41.4, latency_ms=63.0, wall_s=31.2, ran_at=FIRST_RUN, machine="alpha; 2 cores"),
        SceneScore(2, total=5, recognised=5, errors_cm=[0.5], picks_ok=5, picks=5, arm_contacts=0,
                   perception_ms=44.0, latency_ms=70.0, wall_s=33.0, ran_at=FIRST_RUN, machine="alpha; 2 cores"),
        SceneScore(3, total=8, recognised=5, errors_cm=[2.0], picks_ok=4, picks=8,
                   perception_ms=50.0, latency_ms=80.0, wall_s=35.0, problem="the mover stopped",
                   ran_at=FIRST_RUN, machine="alpha; 2 cores"),
    ])
    index = run(tmp_path, [
        SceneScore(3, total=8, recognised=8, errors_cm=[1.0, 3.0], picks_ok=8, picks=8, arm_contacts=2,
                   perception_ms=48.0, latency_ms=75.0, wall_s=34.0, ran_at=SECOND_RUN, machine="beta; 8 cores"),
        # A scene that wrote no output: nothing measured, and the problem under the table.
        SceneScore(4, total=8, wall_s=240.0, problem="no output_4.yaml within 240 s", ran_at=SECOND_RUN,
                   machine="beta; 8 cores"),
    ])

    assert (tmp_path / INDEX).read_text() == index
    assert rows(index) == {
        1: ["1", "3/3", "PASS (>= 3/3)", "0.80 / 1.20", "3/3", "0", "41", "63", "31", FIRST_RUN, "alpha; 2 cores"],
        2: ["2", "5/5", "PASS (>= 4/5)", "0.50 / 0.50", "5/5", "0", "44", "70", "33", FIRST_RUN, "alpha; 2 cores"],
        3: ["3", "8/8", "PASS (>= 6/8)", "2.00 / 3.00", "8/8", "2", "48", "75", "34", SECOND_RUN, "beta; 8 cores"],
        4: ["4", "0/8", "FAIL (>= 8/8)", "-", "0/0", "-", "nan", "nan", "240", SECOND_RUN, "beta; 8 cores"],
    }
    assert "scene 4: no output_4.yaml within 240 s" in index.splitlines()
    assert "the mover stopped" not in index  # the first run's scene 3 went with its file

    # One file pair per scene, each replaced whole (no temporary file left behind).
    assert sorted(path.name for path in tmp_path.iterdir()) == sorted(
        [INDEX] + [f"scorecard_{n}.{kind}" for n in (1, 2, 3, 4) for kind in ("md", "yaml")])
    assert rows((tmp_path / "scorecard_3.md").read_text()) == {3: rows(index)[3]}

    # The YAML has the row's numbers at full precision, and what the row derives from them.
    numbers = yaml.safe_load((tmp_path / "scorecard_3.yaml").read_text())
    assert {key: numbers[key] for key in ("scene", "recognised", "total", "course_bar", "passed", "picks_ok",
                                          "picks", "arm_contacts", "perception_ms", "ran_at", "machine")} == {
        "scene": 3, "recognised": 8, "total": 8, "course_bar": 6, "passed": True, "picks_ok": 8, "picks": 8,
        "arm_contacts": 2, "perception_ms": 48.0, "ran_at": SECOND_RUN, "machine": "beta; 8 cores"}
    assert (numbers["errors_cm"], numbers["centroid_error_mean_cm"], numbers["centroid_error_max_cm"]) == (
        [1.0, 3.0], 2.0, 3.0)
    failed = yaml.safe_load((tmp_path / "scorecard_4.yaml").read_text())
    assert failed["passed"] is False and failed["arm_contacts"] is None and math.isnan(failed["latency_ms"])


def test_an_unreadable_scorecard_is_named_and_the_others_still_listed(tmp_path):
    write_scene(tmp_path, SceneScore(2, total=5, recognised=4, ran_at=FIRST_RUN))
    (tmp_path / "scorecard_1.yaml").write_text("- not\n- a scorecard\n")
    index = rebuild_index(tmp_path)
    assert sorted(rows(index)) == [2]
    assert any(line.startswith("scorecard_1.yaml: unreadable") for line in index.splitlines())


def test_the_printed_table_keeps_its_columns():
    # The run's printout has no when/where columns; the files put them after the numbers.
    score = SceneScore(1, total=3, recognised=3, ran_at=FIRST_RUN, machine="alpha")
    printed, filed = table([score]).splitlines(), table([score], when_and_where=True).splitlines()
    assert printed[0].endswith("| wall time (s) |") and filed[0].endswith("| wall time (s) | ran at | machine |")
    assert filed[2].startswith(printed[2]) and filed[2].endswith(f" {FIRST_RUN} | alpha |")
