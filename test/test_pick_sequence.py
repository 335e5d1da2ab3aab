"""The mover's run (pr2_pick_place.pick_sequence) without ROS: events in, actions out.

Time is whatever the test says it is: ``now`` (s) and stamps (ns) are plain numbers.
"""
import yaml

from pr2_pick_place.pick_plan import Detection, PickAnswer, PickJournal, PickRequest, read_output, write_output
from pr2_pick_place.pick_sequence import (
    CommandYaw, ExcludeFromMap, Log, LogLevel, Phase, PickSequence, PublishReport, RunSettings,
    SendPick,
)
from pr2_pick_place.results import PickReason, PickResult

LEFT_BIN, RIGHT_BIN = (0.0, 0.71, 0.605), (0.0, -0.71, 0.605)
BISCUITS = Detection("biscuits", 0.8, (0.54, -0.24, 0.70))
SOAP = Detection("soap", 0.9, (0.56, 0.0, 0.66))
SOAP2 = Detection("soap2", 0.9, (0.46, 0.22, 0.66))
FRAME = [SOAP2, BISCUITS, SOAP]  # not in pick-list order
SERVICE = "/pick_place_routine"


def settings(tmp_path, **changes) -> RunSettings:
    """Scene 1's pick list (biscuits and soap to the right arm's green box, soap2 to the left
    arm's red one), writing into tmp_path."""
    values = dict(test_scene_num=1, pick_objects=("biscuits", "soap", "soap2"),
                  pick_groups=("green", "green", "red"), dropbox_arms=("left", "right"),
                  dropbox_groups=("red", "green"), dropbox_positions=LEFT_BIN + RIGHT_BIN, model="",
                  output_dir=str(tmp_path), stable_frames=3, execute_picks=True, service_wait=10.0,
                  pick_timeout=120.0, map_wait=3.0, turn_to_look=(), look_frames=15, merge_distance=0.05)
    values.update(changes)
    return RunSettings(**values)


def started(tmp_path, resume=False, **changes) -> PickSequence:
    sequence = PickSequence(settings(tmp_path, **changes), SERVICE)
    sequence.start(0.0, resume=resume)
    return sequence


def clouds(detections):
    """Stand-ins for the detections' clusters: the sequence only passes them on."""
    return {d: f"cloud of {d.label} at {d.centroid}" for d in detections}


def see(sequence, detections, stamp=0, now=0.0):
    return sequence.detections(detections, clouds(detections), stamp, now)


def sent(actions) -> list[PickRequest]:
    return [action.request for action in actions if isinstance(action, SendPick)]


def ask_next(sequence, now, stamp=0, map_listening=False) -> PickRequest:
    """A tick with the service up; the one request it sends."""
    [request] = sent(sequence.tick(now, stamp, service_ready=True, map_listening=map_listening))
    return request


def request(name, arm, pick, place) -> PickRequest:
    return PickRequest(1, name, arm, pick, place)


def test_after_three_equal_frames_it_asks_for_the_three_picks_in_pick_list_order(tmp_path):
    sequence = PickSequence(settings(tmp_path), SERVICE)
    assert sequence.start(0.0, resume=False) == [
        Log(LogLevel.INFO, "scene 1: waiting for 3 stable frames to pick biscuits, soap, soap2")]
    assert sequence.phase is Phase.WAITING_FOR_LABELS
    assert see(sequence, FRAME) == [] and see(sequence, FRAME) == []
    assert not (tmp_path / "output_1.yaml").exists()

    output = tmp_path / "output_1.yaml"
    assert see(sequence, FRAME, now=0.3) == [Log(LogLevel.INFO, f"wrote {output} with 3 of 3 objects")]
    assert [r.object_name for r in read_output(output)] == ["biscuits", "soap", "soap2"]
    assert sequence.phase is Phase.WAITING_FOR_SERVICE and sequence.written == output

    asked = []
    for now, success in ((1.0, True), (2.0, False), (3.0, True)):
        asked.append(ask_next(sequence, now))
        assert sequence.phase is Phase.WAITING_FOR_ANSWER
        last = sequence.pick_answered(asked[-1], success, now + 0.5)
    assert asked == [request("biscuits", "right", BISCUITS.centroid, RIGHT_BIN),
                     request("soap", "right", SOAP.centroid, RIGHT_BIN),
                     request("soap2", "left", SOAP2.centroid, LEFT_BIN)]
    assert sequence.phase is Phase.DONE
    assert sequence.answers == [PickAnswer("biscuits", "right", True), PickAnswer("soap", "right", False),
                                PickAnswer("soap2", "left", True)]
    assert last[-2:] == [
        Log(LogLevel.INFO, f"scene 1: 3/3 recognised, 2 picks succeeded; output {output}"),
        PublishReport({"test_scene_num": 1, "state": "done", "error": None, "output": str(output),
                       "not_found": [], "picks": [
                           {"object": "biscuits", "arm": "right", "success": True, "arm_contacts": None},
                           {"object": "soap", "arm": "right", "success": False, "arm_contacts": None},
                           {"object": "soap2", "arm": "left", "success": True, "arm_contacts": None}]})]
    assert not (tmp_path / "output_1.picks.yaml").exists()  # a finished run leaves no journal


def test_a_changed_or_empty_frame_starts_the_count_again(tmp_path):
    sequence = started(tmp_path)
    for frame in ([SOAP, BISCUITS], [SOAP, BISCUITS], [SOAP], [SOAP], [], [], []):
        assert see(sequence, frame) == []
    assert sequence.phase is Phase.WAITING_FOR_LABELS
    assert see(sequence, [SOAP]) == [] and see(sequence, [SOAP]) == []
    actions = see(sequence, [SOAP])
    assert actions[:2] == [Log(LogLevel.WARNING, "pick-list object 'biscuits' was not recognised in the scene"),
                           Log(LogLevel.WARNING, "pick-list object 'soap2' was not recognised in the scene")]
    assert sequence.missing == ["biscuits", "soap2"]
    assert ask_next(sequence, 1.0).object_name == "soap"


def test_a_late_answer_is_awaited_and_its_true_outcome_journaled_before_the_next_request(tmp_path):
    sequence = started(tmp_path, stable_frames=1, pick_timeout=5.0)
    see(sequence, FRAME)
    biscuits = ask_next(sequence, now=10.0)
    journal = tmp_path / "output_1.picks.yaml"
    assert yaml.safe_load(journal.read_text())["picks"] == [  # in the journal before it is sent
        {"object": "biscuits", "arm": "right", "success": None, "in_flight": True}]
    assert sequence.tick(15.0, 0, service_ready=True, map_listening=False) == []
    overdue = sequence.tick(15.1, 0, service_ready=True, map_listening=False)
    assert overdue[0] == Log(LogLevel.ERROR, "pick-place of biscuits: no answer within pick_timeout 5 s; "
                                             "still waiting for it before the next request")
    assert isinstance(overdue[1], PublishReport) and overdue[1].document["picks"] == []
    assert "the answer on biscuits is overdue" in sequence.describe()
    # Nothing else is sent while it is out, and the overdue line is said once.
    assert sequence.tick(60.0, 0, service_ready=True, map_listening=False) == []
    assert sequence.phase is Phase.WAITING_FOR_ANSWER
    actions = sequence.pick_answered(biscuits, True, 61.0)
    assert Log(LogLevel.INFO, "pick-place of biscuits: success (late)") in actions
    assert sequence.answers == [PickAnswer("biscuits", "right", True)]
    assert yaml.safe_load(journal.read_text())["picks"][-1] == {
        "object": "biscuits", "arm": "right", "success": True}
    assert ask_next(sequence, 61.1).object_name == "soap"


def killed_mid_pick(tmp_path):
    """A journal as a mover killed while biscuits' request was in flight leaves it."""
    sequence = started(tmp_path, stable_frames=1)
    see(sequence, FRAME)
    ask_next(sequence, now=1.0)
    return tmp_path / "output_1.picks.yaml"


def test_a_resumed_run_does_not_ask_again_for_an_in_flight_object_that_is_gone(tmp_path):
    killed_mid_pick(tmp_path)
    resumed = PickSequence(settings(tmp_path, stable_frames=1, pick_timeout=30.0), SERVICE)
    assert Log(LogLevel.WARNING, "a pick of biscuits was in flight: waiting pick_timeout 30 s for it "
                                 "to end before looking") in resumed.start(100.0, resume=True)
    # The table is not looked at until the earlier request has surely ended.
    assert see(resumed, FRAME, now=129.0) == [] and resumed.phase is Phase.WAITING_FOR_LABELS
    actions = see(resumed, [SOAP, SOAP2], now=130.5)  # biscuits is in the bin now
    assert Log(LogLevel.WARNING, "biscuits was being picked when the mover stopped and is no longer on "
                                 "the table: taken as moved by that request, not asked for again") in actions
    assert [ask_next(resumed, 131.0).object_name] == ["soap"]
    assert PickAnswer("biscuits", "right", None) in resumed.answers


def test_a_resumed_run_asks_again_for_an_in_flight_object_still_on_the_table(tmp_path):
    killed_mid_pick(tmp_path)
    resumed = PickSequence(settings(tmp_path, stable_frames=1, pick_timeout=30.0), SERVICE)
    resumed.start(100.0, resume=True)
    see(resumed, FRAME, now=131.0)
    assert ask_next(resumed, 132.0).object_name == "biscuits"


def test_a_missing_service_ends_the_run_in_an_error_after_service_wait(tmp_path):
    sequence = started(tmp_path, stable_frames=1, service_wait=2.0)
    see(sequence, FRAME, now=1.0)
    assert sequence.tick(3.0, 0, service_ready=False, map_listening=False) == []
    actions = sequence.tick(3.1, 0, service_ready=False, map_listening=False)
    reason = (f"service {SERVICE} is not available (is tabletop_sim running?); 3 picks not sent, "
              f"{tmp_path / 'output_1.yaml'} was written")
    assert actions[0] == Log(LogLevel.ERROR, reason)
    assert actions[1].document["state"] == "error" and actions[1].document["error"] == reason
    assert sequence.phase is Phase.ERROR and sequence.describe() == reason
    assert [answer.success for answer in sequence.answers] == [None, None, None]


def test_a_resumed_run_skips_what_the_journal_placed_and_keeps_its_output_entry(tmp_path):
    output = tmp_path / "output_1.yaml"
    first = request("biscuits", "right", BISCUITS.centroid, RIGHT_BIN)
    write_output(output, [first])
    PickJournal.for_output(output, 1).record(PickAnswer("biscuits", "right", True))

    sequence = PickSequence(settings(tmp_path, stable_frames=1), SERVICE)
    assert sequence.start(0.0, resume=True)[0] == Log(LogLevel.WARNING, (
        f"resuming the unfinished run in {tmp_path / 'output_1.picks.yaml'}: already placed biscuits "
        f"(delete the file, or call ~/run, to start afresh)"))
    # Biscuits is in its box; something else is labelled biscuits now.
    see(sequence, [Detection("biscuits", 0.6, (0.7, 0.3, 0.7)), SOAP, SOAP2])
    assert read_output(output)[0] == first
    asked = []
    for now in (1.0, 2.0):
        asked.append(ask_next(sequence, now).object_name)
        sequence.pick_answered(sequence.current, True, now + 0.5)
    assert asked == ["soap", "soap2"]
    assert sequence.answers == [PickAnswer("biscuits", "right", True), PickAnswer("soap", "right", True),
                                PickAnswer("soap2", "left", True)]
    assert sequence.phase is Phase.DONE


def test_a_fresh_run_removes_an_unfinished_runs_journal(tmp_path):
    journal = PickJournal.for_output(tmp_path / "output_1.yaml", 1)
    journal.record(PickAnswer("biscuits", "right", True))
    sequence = started(tmp_path, resume=False, stable_frames=1)
    assert not journal.path.exists()
    see(sequence, FRAME)
    assert ask_next(sequence, 1.0).object_name == "biscuits"


def test_a_failure_report_carries_its_contacts_into_the_run_report(tmp_path):
    sequence = started(tmp_path, stable_frames=1, pick_objects=("soap2",), pick_groups=("red",))
    see(sequence, FRAME)
    soap2 = ask_next(sequence, 1.0)
    finished = sequence.pick_answered(soap2, False, 2.0)
    assert sequence.phase is Phase.DONE
    assert finished[-1].document["picks"] == [
        {"object": "soap2", "arm": "left", "success": False, "arm_contacts": None}]
    # The simulator's report comes after the answer, and the run's: the report is told again.
    failure = PickResult(PickReason.GRASP_FAILED, "grasp failed: the left gripper closed without holding soap2",
                         (("l_gripper_l_finger_tip_link", "obj_book"), ("l_gripper_palm_link", "obj_glue")))
    [again] = sequence.pick_report("soap2", failure)
    assert again.document["picks"] == [{"object": "soap2", "arm": "left", "success": False, "arm_contacts": 2}]
    assert sequence.reports["soap2"].touched[0] == ("l_gripper_l_finger_tip_link", "obj_book")


def test_a_report_before_the_run_ends_waits_for_the_runs_report(tmp_path):
    sequence = started(tmp_path, stable_frames=1)
    see(sequence, FRAME)
    biscuits = ask_next(sequence, 1.0)
    assert sequence.pick_report("biscuits", PickResult(PickReason.PLACED, "biscuits placed")) == []
    sequence.pick_answered(biscuits, True, 2.0)
    assert sequence.report()["picks"] == [
        {"object": "biscuits", "arm": "right", "success": True, "arm_contacts": 0}]


def test_the_target_leaves_the_collision_map_before_each_request(tmp_path):
    # Two sightings labelled soap2: the exclusion is the cloud of the one the pick pose came from.
    stray = Detection("soap2", 0.5, (0.7, 0.3, 0.7))
    sequence = started(tmp_path, stable_frames=1, map_wait=3.0)
    see(sequence, [BISCUITS, SOAP, SOAP2, stray])
    assert sequence.tick(1.0, 100, service_ready=True, map_listening=True) == [
        ExcludeFromMap(clouds([BISCUITS])[BISCUITS], 100)]
    assert sequence.phase is Phase.WAITING_FOR_MAP
    assert sequence.collision_map(99, 1.1) == []  # the map from before the exclusion
    # A map stamped later, but published before the node had the exclusion: not the answer.
    assert sequence.collision_map(120, 1.2) == []
    assert sequence.tick(3.9, 150, service_ready=True, map_listening=True) == []
    assert sent(sequence.collision_map(100, 2.0)) == [request("biscuits", "right", BISCUITS.centroid, RIGHT_BIN)]
    sequence.pick_answered(sequence.current, True, 3.0)
    # No collision map node listening: asked at once.
    assert ask_next(sequence, 4.0, stamp=200, map_listening=False).object_name == "soap"
    sequence.pick_answered(sequence.current, True, 5.0)
    assert sequence.tick(6.0, 300, service_ready=True, map_listening=True) == [
        ExcludeFromMap(clouds([SOAP2])[SOAP2], 300)]
    assert sequence.tick(8.9, 400, service_ready=True, map_listening=True) == []
    actions = sequence.tick(9.0, 500, service_ready=True, map_listening=True)
    assert actions[0] == Log(LogLevel.WARNING, "no collision map without soap2 within map_wait 3.0 s; "
                                               "asking anyway")
    assert [r.object_name for r in sent(actions)] == ["soap2"]


def test_map_wait_0_sends_no_exclusion(tmp_path):
    sequence = started(tmp_path, stable_frames=1, map_wait=0.0)
    see(sequence, FRAME)
    assert ask_next(sequence, 1.0, map_listening=True).object_name == "biscuits"


def test_it_turns_to_each_yaw_looks_after_arriving_and_plans_from_the_merged_views(tmp_path):
    book, glue = Detection("book", 0.7, (-0.03, 0.69, 0.65)), Detection("glue", 0.7, (-0.29, 0.88, 0.87))
    glue_again = Detection("glue", 0.6, (-0.28, 0.87, 0.87))
    sequence = PickSequence(settings(tmp_path, pick_objects=("book", "glue", "soap"),
                                     pick_groups=("red", "red", "green"), turn_to_look=(1.57, -1.57),
                                     stable_frames=2, look_frames=3), SERVICE)
    assert sequence.start(0.0, resume=False)[-1] == CommandYaw(1.57)
    assert sequence.phase is Phase.LOOKING_AROUND
    assert sequence.describe() == "turned to yaw 1.57 to look (0 of 2 views taken)"
    # Not there yet: the command again after a second (the controller may have missed it).
    assert sequence.tick(0.9, 0, service_ready=True, map_listening=False) == []
    assert sequence.tick(1.1, 0, service_ready=True, map_listening=False) == [CommandYaw(1.57)]
    assert see(sequence, [book, glue], stamp=10) == see(sequence, [book, glue], stamp=20) == []  # still turning
    sequence.joint_state(1.57, stamp_ns=30)
    assert see(sequence, [book, glue], stamp=25) == []  # captured before it arrived
    assert see(sequence, [book, glue], stamp=40, now=2.0) == []
    assert see(sequence, [book, glue], stamp=50, now=2.1) == [
        Log(LogLevel.INFO, "looked at yaw 1.57: book, glue"), CommandYaw(-1.57)]
    sequence.joint_state(-1.57, stamp_ns=60)
    see(sequence, [SOAP, glue_again], stamp=70)
    actions = see(sequence, [SOAP, glue_again], stamp=80, now=3.0)
    assert actions[0] == Log(LogLevel.INFO, "looked at yaw -1.57: glue, soap")
    assert sequence.phase is Phase.WAITING_FOR_SERVICE
    written = read_output(tmp_path / "output_1.yaml")
    assert [(r.object_name, r.pick_position) for r in written] == [
        ("book", book.centroid), ("glue", glue.centroid), ("soap", SOAP.centroid)]
    # The map loses the cluster of the view that saw the object.
    assert sequence.tick(4.0, 90, service_ready=True, map_listening=True) == [
        ExcludeFromMap(clouds([book])[book], 90)]


def test_a_bad_pick_list_is_an_error_with_a_report_and_no_file(tmp_path):
    sequence = PickSequence(settings(tmp_path, pick_groups=("green", "green", "purple")), SERVICE)
    log, report = sequence.start(0.0, resume=False)
    assert sequence.phase is Phase.ERROR and "purple" in sequence.error
    assert log == Log(LogLevel.ERROR, sequence.error)
    assert report.document == {"test_scene_num": 1, "state": "error", "error": sequence.error, "output": None,
                               "not_found": [], "picks": []}
    assert not sequence.wants_detections and see(sequence, FRAME) == []
    assert not list(tmp_path.iterdir())


def test_an_unset_scene_says_which_file_to_pass(tmp_path):
    sequence = started(tmp_path, test_scene_num=0)
    assert sequence.error == "test_scene_num is not set: pass --params-file config/pick_list_N.yaml"


def test_without_execute_picks_the_run_ends_with_the_file(tmp_path):
    sequence = started(tmp_path, stable_frames=1, execute_picks=False)
    actions = see(sequence, FRAME)
    assert sequence.phase is Phase.DONE and sent(actions) == []
    assert isinstance(actions[-1], PublishReport) and actions[-1].document["picks"] == []
    assert (tmp_path / "output_1.yaml").exists()


def test_a_pick_result_says_what_the_arm_touched_only_when_it_moved():
    touched = (("r_forearm_link", "obj_snacks"),)
    assert str(PickResult(PickReason.PLACED, "soap placed", touched)) == (
        "soap placed; arm contacts: 1 (r_forearm_link-obj_snacks)")
    assert str(PickResult(PickReason.PLACED, "soap placed")) == "soap placed; arm contacts: 0"
    refused = PickResult(PickReason.BLOCKED_BY_MAP, "refused: the lift would pass 0.012 m from the collision map")
    assert str(refused) == refused.message and not refused.success and refused.arm_contacts == 0


def test_an_unknown_object_is_never_picked_and_the_mover_says_so(tmp_path):
    # The classifier could not place the soap: it comes out unknown, and a stranger too.
    unknown_soap = Detection("unknown", 0.95, (0.56, 0.0, 0.66))
    stranger = Detection("unknown", 0.99, (0.60, 0.10, 0.66))
    sequence = started(tmp_path, stable_frames=1)
    actions = see(sequence, [SOAP2, BISCUITS, unknown_soap, stranger])
    logs = [a for a in actions if isinstance(a, Log)]
    assert Log(LogLevel.WARNING, "pick-list object 'soap' was not recognised in the scene") in logs
    assert any(log.level is LogLevel.WARNING and "leaving 2 unknown object(s) on the table, not picked"
               in log.text and "(0.56, 0.00, 0.66)" in log.text for log in logs)
    assert [r.object_name for r in read_output(tmp_path / "output_1.yaml")] == ["biscuits", "soap2"]
    asked = [ask_next(sequence, 1.0)]
    sequence.pick_answered(asked[0], True, 1.5)
    asked.append(ask_next(sequence, 2.0))
    assert [r.object_name for r in asked] == ["biscuits", "soap2"]


def test_a_pick_list_naming_unknown_is_refused(tmp_path):
    sequence = PickSequence(settings(tmp_path, pick_objects=("biscuits", "soap", "unknown")), SERVICE)
    sequence.start(0.0, resume=False)
    assert sequence.phase is Phase.ERROR and "never picked" in sequence.error
