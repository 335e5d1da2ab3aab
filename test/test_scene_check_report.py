"""scene_check's report: why each known object came out unknown, and the totals of the goal."""
from pr2_tools.scene_check import SceneResult, report, summary


def test_the_report_explains_unknowns_and_the_summary_counts_them_and_wrong_labels():
    result = SceneResult(
        "random 7", ["soap", "glue", "book"],
        [("soap", "soap", 0.9, 500), ("glue", "unknown", 0.7, 53), ("book", "eraser", 0.6, 80),
         ("(none)", "unknown", 0.4, 31)],
        ("", "guess glue, colour 0.75, size 2.71, may be partly hidden", "", ""))
    lines = report([result]).splitlines()
    assert lines[2] == ("  glue           -> unknown        0.70     53 points  WRONG  "
                        "(guess glue, colour 0.75, size 2.71, may be partly hidden)")
    assert lines[1].endswith("points  ok")
    assert summary([result]) == (
        "total: 1/3 objects recognised in 1 scenes (1/3 of those with a cluster of their own); "
        "of 3 clusters of known objects, 1 labelled unknown, 1 labelled another object")


def test_leave_out_checks_the_scenes_with_a_model_that_never_saw_the_object():
    import pytest

    from pr2_tools.scene_check import leave_out_table

    # Test scene 1's soap stands alone: a model trained without soap calls it unknown.
    table = leave_out_table("soap", [("test1", None)], None, None, None, 0)
    assert table.splitlines()[2] == "| soap | 1 | 100.0 % |"
    with pytest.raises(ValueError, match=r"--leave-out \['mug'\]: not in the dataset"):
        leave_out_table("mug", [("test1", None)], None, None, None, 0)


def test_scene_check_renders_at_the_resolution_asked_for_and_refuses_a_bad_one(capsys, monkeypatch):
    from pr2_sim import simulator
    from pr2_tools import scene_check

    sizes, real = [], simulator.Simulator

    def recording(*args, **kwargs):
        sim = real(*args, **kwargs)
        sizes.append((sim.camera.width, sim.camera.height))
        return sim

    monkeypatch.setattr(simulator, "Simulator", recording)
    assert scene_check.main(["--scenes", "test1", "--resolution", "640x360"]) == 0
    assert sizes == [(640, 360)]
    assert capsys.readouterr().out.splitlines()[0] == "test1: 3/3 recognised"
    assert scene_check.main(["--scenes", "test1", "--resolution", "640"]) == 2
    assert capsys.readouterr().err.strip() == (
        "scene_check: error: --resolution '640': give WIDTHxHEIGHT in pixels, e.g. 640x360")
