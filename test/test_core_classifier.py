"""Model files: safe save/load, refusal of bad files, feature-config checks, predict."""
import pickle

import numpy as np
import pytest

from pr2_perception.classifier import (FeatureConfigMismatch, ModelError, ModelNotFoundError,
                                       fit_classifier, load_model, predict, save_model)
from pr2_perception.classifier import calibrate_open_set
from pr2_perception.features import SHAPE_LENGTH, FeatureConfig

CONFIG = FeatureConfig()


def _data(seed=0):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(0, 1, (3, CONFIG.length))
    labels = np.repeat(["soap", "glue", "book"], 20)
    features = centres[np.repeat([0, 1, 2], 20)] + rng.normal(0, 0.05, (60, CONFIG.length))
    return features, labels


def test_save_load_round_trip(tmp_path):
    features, labels = _data()
    model = fit_classifier(features, labels, CONFIG, metadata={"samples": 60})
    path = tmp_path / "model.skops"
    save_model(path, model)
    loaded = load_model(path, CONFIG)
    assert loaded.labels == model.labels and loaded.feature_config == CONFIG
    assert loaded.metadata == {"samples": 60}
    a = predict(model, features)
    b = predict(loaded, features)
    assert a[0] == b[0] and np.allclose(a[1], b[1])
    assert a[0] == list(labels)  # separable data: all right
    assert ((a[1] > 1 / 3) & (a[1] <= 1)).all()


def test_predict_single_vector_and_two_classes():
    features, labels = _data()
    keep = labels != "book"
    model = fit_classifier(features[keep], labels[keep], CONFIG)
    label, confidence = predict(model, features[0])
    assert label == ["soap"] and 0.5 < confidence[0] <= 1
    with pytest.raises(ValueError, match=f"\\(n, {CONFIG.length}\\)"):
        predict(model, features[:, :10])


def test_standardising_is_the_fitted_scaler_s_transform_bit_for_bit():
    features, labels = _data()
    model = fit_classifier(features, labels, CONFIG)
    rows = features[:, :CONFIG.appearance_length] * 1.5  # beyond the training range: clipped
    want = np.clip(model.scaler.transform(rows), -model.clip, model.clip)
    assert np.abs(want).max() == model.clip
    assert np.array_equal(model.standardise(features * 1.5), want)


def test_the_whole_array_decision_is_scikit_learn_s_to_rounding():
    from pr2_perception.paths import models_dir, resolve_data_path
    from pr2_perception.pipeline import load_params
    from pr2_perception.svc_decision import SVCDecision
    from pr2_tools import defaults

    config = load_params(defaults.params_file()).classifier.feature_config
    shipped = load_model(models_dir() / "classifier" / "model.skops", config)
    captures = np.load(resolve_data_path("models/classifier/training_set.npz"))["features"]
    rows = shipped.standardise(captures)
    assert isinstance(shipped.decision, SVCDecision)
    want = shipped.classifier.decision_function(rows)
    assert np.abs(shipped.decision(rows) - want).max() < 1e-12
    assert predict(shipped, captures)[0] == list(shipped.classifier.predict(rows))
    features, labels = _data()
    for kernel in ("linear", "poly", "rbf", "sigmoid"):
        model = fit_classifier(features, labels, CONFIG, kernel=kernel)
        rows = model.standardise(features * 1.2)
        got, want = model.decision(rows), model.classifier.decision_function(rows)
        assert np.abs(got - want).max() < 1e-12, kernel
    # Two classes: scikit-learn's own (one signed value per row).
    two = fit_classifier(features[labels != "book"], labels[labels != "book"], CONFIG)
    assert not isinstance(two.decision, SVCDecision)


def test_missing_file_names_path_and_training_command(tmp_path):
    with pytest.raises(ModelNotFoundError, match=r"nope\.skops.*train_svm"):
        load_model(tmp_path / "nope.skops")


def test_garbage_and_pickle_files_are_refused(tmp_path):
    (tmp_path / "junk.skops").write_bytes(b"\x00garbage" * 10)
    with pytest.raises(ModelError, match="not a valid model file"):
        load_model(tmp_path / "junk.skops")
    # A pickle would run code on load; it must be refused, not unpickled.
    (tmp_path / "model.pkl").write_bytes(pickle.dumps({"classifier": "x"}))
    with pytest.raises(ModelError, match="not a valid model file"):
        load_model(tmp_path / "model.pkl")


class Untrusted:
    pass


def test_untrusted_types_are_refused(tmp_path):
    import skops.io as sio

    path = tmp_path / "evil.skops"
    sio.dump({"format": "pr2_perception.classifier", "payload": Untrusted()}, path)
    with pytest.raises(ModelError, match="untrusted types"):
        load_model(path)


def test_wrong_structure_is_refused(tmp_path):
    import skops.io as sio

    path = tmp_path / "other.skops"
    sio.dump({"something": [1, 2, 3]}, path)
    with pytest.raises(ModelError, match="format marker"):
        load_model(path)


def test_feature_config_mismatch_names_the_fields(tmp_path):
    features, labels = _data()
    path = tmp_path / "model.skops"
    save_model(path, fit_classifier(features, labels, CONFIG))
    runtime = FeatureConfig(colour_space="rgb", normal_radius=0.03)
    with pytest.raises(FeatureConfigMismatch) as error:
        load_model(path, runtime)
    assert set(error.value.differences) == {"colour_space", "normal_radius"}
    assert "colour_space: model 'hsv' vs runtime 'rgb'" in str(error.value)
    assert load_model(path).feature_config == CONFIG  # no runtime config: no check


def _corrupt(obj, name, value):
    setattr(obj, name, value)


# One fitted attribute damaged at a time: each file is made only of trusted types
# and loaded without complaint before load-time validation existed, then misread
# in libsvm, gave wrong labels, or raised on every frame.
CORRUPTIONS = {
    "support_vectors_": lambda m: _corrupt(m.classifier, "support_vectors_",
                                           m.classifier.support_vectors_[:-3]),
    "_dual_coef_": lambda m: _corrupt(m.classifier, "_dual_coef_", m.classifier._dual_coef_[:, :-3]),
    "_intercept_": lambda m: _corrupt(m.classifier, "_intercept_", m.classifier._intercept_[:-1]),
    "_n_support": lambda m: _corrupt(m.classifier, "_n_support",
                                     m.classifier._n_support + np.int32(5)),
    "support_": lambda m: _corrupt(m.classifier, "support_", m.classifier.support_[:-1]),
    "_impl": lambda m: _corrupt(m.classifier, "_impl", "bogus"),
    "kernel": lambda m: _corrupt(m.classifier, "kernel", "precomputed"),
    "_gamma": lambda m: _corrupt(m.classifier, "_gamma", np.float64("nan")),
    "_probA": lambda m: _corrupt(m.classifier, "_probA", np.ones(7)),
    "classes_": lambda m: _corrupt(m.classifier, "classes_", m.classifier.classes_[[0, 0, 1]]),
    "support_vectors_ (finite)": lambda m: m.classifier.support_vectors_.__setitem__((0, 0), np.inf),
    "scale_": lambda m: m.scaler.scale_.__setitem__(4, 0.0),
    "mean_": lambda m: _corrupt(m.scaler, "mean_", m.scaler.mean_[:-1]),
}


@pytest.mark.parametrize("field", list(CORRUPTIONS))
def test_corrupt_fitted_arrays_are_refused_naming_file_and_field(tmp_path, field):
    features, labels = _data()
    model = fit_classifier(features, labels, CONFIG)
    CORRUPTIONS[field](model)
    path = tmp_path / "corrupt.skops"
    save_model(path, model)
    with pytest.raises(ModelError) as error:
        load_model(path, CONFIG)
    message = str(error.value)
    assert str(path) in message
    assert field.split()[0] in message, message


def test_shipped_model_passes_validation():
    from pr2_perception.paths import models_dir

    from pr2_perception.pipeline import load_params
    from pr2_tools import defaults

    path = models_dir() / "classifier" / "model.skops"
    assert path.is_file(), "the repository ships a trained model"
    # The shipped model goes with the shipped parameters' features.
    model = load_model(path, load_params(defaults.params_file()).classifier.feature_config)
    assert len(model.labels) >= 2
    # ... and ships with the open set on.
    assert model.open_set is not None and model.open_set.thresholds.shape == (len(model.labels), 2)


@pytest.mark.parametrize("payload", ["estimator", "ufunc"])
def test_types_skops_trusts_by_default_are_refused(tmp_path, payload):
    # skops trusts every scikit-learn estimator and NumPy/SciPy ufuncs by default;
    # a model file may hold only the types TRUSTED_TYPES names.
    from sklearn.linear_model import LogisticRegression

    features, labels = _data()
    model = fit_classifier(features, labels, CONFIG)
    extra = LogisticRegression() if payload == "estimator" else np.add
    path = tmp_path / "extra.skops"
    save_model(path, type(model)(model.classifier, model.scaler, model.labels, model.feature_config,
                                 {"extra": extra}, model.clip))
    with pytest.raises(ModelError, match="untrusted types"):
        load_model(path, CONFIG)


# --------------------------------------------------------------------------- open set

def _open_model(percentile=99.5):
    from pr2_perception.classifier import calibrate_open_set

    features, labels = _data()
    model = fit_classifier(features, labels, CONFIG)
    return calibrate_open_set(model, features, labels, percentile=percentile), features, labels


def test_a_cluster_unlike_every_training_object_is_unknown_and_a_known_one_is_not(tmp_path):
    from pr2_perception.classifier import UNKNOWN_LABEL, predict_open_set

    model, features, labels = _open_model()
    rng = np.random.default_rng(5)
    known = features[::7] + rng.normal(0, 0.01, features[::7].shape)
    names, _, guesses, novelties = predict_open_set(model, known)
    assert names == guesses == list(labels[::7]) and (novelties <= 1).all()
    # Colours no training capture had (far off every class), shapes like a known one's.
    stranger = features[:1].copy()
    stranger[0, :3 * CONFIG.colour_bins] = rng.uniform(2, 3, 3 * CONFIG.colour_bins)
    names, confidences, guesses, novelties = predict_open_set(model, stranger)
    assert names == [UNKNOWN_LABEL] and guesses[0] in model.labels and novelties[0] > 1
    # ... and a closed-set predict would still have given it a label, confidently or not.
    assert predict(model, stranger)[0] == guesses
    # The test survives the file.
    path = tmp_path / "open.skops"
    save_model(path, model)
    loaded = load_model(path, CONFIG)
    assert np.array_equal(loaded.open_set.thresholds, model.open_set.thresholds)
    assert predict_open_set(loaded, stranger)[0] == [UNKNOWN_LABEL]


def test_a_cluster_of_known_colours_but_another_size_is_unknown_unless_smaller():
    from pr2_perception.classifier import UNKNOWN_LABEL, novelties, predict_open_set

    features, labels = _data()
    rng = np.random.default_rng(3)
    # Every soap about 10 x 6 x 5 cm (each view shows 80 to 125 % of each extent); the
    # others anything in the data.
    soap = labels == "soap"
    features[soap, -SHAPE_LENGTH:] = (0.10, 0.06, 0.05) * rng.uniform(0.8, 1.25, (20, 3))
    model = fit_classifier(features, labels, CONFIG)
    # Thresholds at 1.5 times the largest held-out distance (20 captures a class).
    model = calibrate_open_set(model, features, labels, percentile=100.0, tolerance=1.5)
    row = features[np.flatnonzero(soap)[:1]].copy()
    twice = row.copy()
    twice[0, -SHAPE_LENGTH:] *= 2.0  # soap's colours, twice its size
    names, _, guesses, _ = predict_open_set(model, twice)
    assert guesses == ["soap"] and names == [UNKNOWN_LABEL]
    colour, size = novelties(model, twice, guesses)[0]
    assert colour <= 1 < size  # the size test alone found it
    # A soap half hidden (its height halved) is smaller than every capture, and a
    # shortfall counts less than an excess: still soap.
    hidden = row.copy()
    hidden[0, -1] *= 0.5
    assert predict_open_set(model, hidden)[0] == ["soap"]
    # The same shortfall counted in full would not be.
    strict = calibrate_open_set(fit_classifier(features, labels, CONFIG), features, labels,
                                percentile=100.0, tolerance=1.5, shortfall_weight=1.0)
    assert predict_open_set(strict, hidden)[0] == [UNKNOWN_LABEL]


def test_an_occluded_cluster_may_be_any_smaller_but_not_larger():
    from pr2_perception.classifier import UNKNOWN_LABEL, novelties, predict_open_set

    features, labels = _data()
    rng = np.random.default_rng(3)
    soap = labels == "soap"
    features[soap, -SHAPE_LENGTH:] = (0.10, 0.06, 0.05) * rng.uniform(0.8, 1.25, (20, 3))
    model = calibrate_open_set(fit_classifier(features, labels, CONFIG), features, labels,
                               percentile=100.0, tolerance=1.5)
    row = features[np.flatnonzero(soap)[:1]]
    sliver = row.copy()
    sliver[0, -SHAPE_LENGTH:] *= (0.5, 0.3, 0.2)  # a soap mostly hidden behind a neighbour
    twice = row.copy()
    twice[0, -SHAPE_LENGTH:] *= 2.0
    both = np.concatenate([sliver, twice])
    # Seen whole, the sliver is too small for any soap capture ...
    names, _, guesses, _ = predict_open_set(model, both)
    assert guesses == ["soap", "soap"] and names == [UNKNOWN_LABEL, UNKNOWN_LABEL]
    # ... possibly hidden, its size is a lower bound and it stays soap; an excess still counts.
    names, _, _, found = predict_open_set(model, both, np.array([True, True]))
    assert names == ["soap", UNKNOWN_LABEL] and found[0] <= 1 < found[1]
    size = novelties(model, both, guesses, np.array([True, False]))[:, 1]
    assert size[0] == 0.0 and size[1] == novelties(model, both, guesses)[1, 1]
    with pytest.raises(ValueError, match=r"occluded must be an \(2,\) bool array"):
        predict_open_set(model, both, np.array([1, 0]))


def test_thresholds_come_from_held_out_distances_and_groups_hold_out_more():
    from pr2_perception.classifier import calibrate_open_set

    features, labels = _data()
    model = fit_classifier(features, labels, CONFIG)
    loose = calibrate_open_set(model, features, labels, percentile=100.0).open_set
    tight = calibrate_open_set(model, features, labels, percentile=50.0).open_set
    assert (tight.thresholds < loose.thresholds).all()
    # Against captures of other groups only, the nearest is never nearer.
    groups = np.tile(np.arange(4), 15)
    grouped = calibrate_open_set(model, features, labels, groups, percentile=50.0).open_set
    assert (grouped.thresholds >= tight.thresholds).all()
    with pytest.raises(ValueError, match="percentile"):
        calibrate_open_set(model, features, labels, percentile=0.0)
    # The tolerance scales both thresholds.
    wider = calibrate_open_set(model, features, labels, percentile=50.0, tolerance=2.0).open_set
    assert np.allclose(wider.thresholds, 2.0 * tight.thresholds / tight.tolerance)
    with pytest.raises(ValueError, match="tolerance"):
        calibrate_open_set(model, features, labels, tolerance=0.5)


@pytest.mark.parametrize("field, value, message", [
    ("thresholds", "negative", "thresholds must be"),
    ("thresholds", "short", "thresholds must be"),
    ("reference_classes", "out_of_range", "reference_classes must index"),
    ("references", "nan", "references must be C-ordered and finite"),
    ("references", "float32", "references must be a 2-D float64"),
    ("columns", 10_000, "columns must be"),
    ("percentile", 150.0, "percentile must be"),
    ("tolerance", 0.5, "tolerance must be"),
    ("sizes", "short", "references has shape"),
    ("extra", 1, "must be a dict with exactly the keys"),
])
def test_a_damaged_open_set_is_refused_naming_the_field(tmp_path, field, value, message):
    import skops.io as sio

    model, _, _ = _open_model()
    path = tmp_path / "model.skops"
    save_model(path, model)
    content = sio.load(path, trusted=["sklearn.svm._classes.SVC",
                                      "sklearn.preprocessing._data.StandardScaler"])
    entry = content["open_set"]
    if value == "negative":
        entry[field] = -entry[field]
    elif value == "short":
        entry[field] = entry[field][:-1].copy()
    elif value == "out_of_range":
        entry[field] = entry[field] + 5
    elif value == "nan":
        entry[field] = entry[field].copy()
        entry[field][0, 0] = np.nan
    elif value == "float32":
        entry[field] = entry[field].astype(np.float32)
    else:
        entry[field] = value
    sio.dump(content, path)
    with pytest.raises(ModelError, match=f"open_set: {message}"):
        load_model(path, CONFIG)


def test_a_model_file_without_an_open_set_still_loads_and_labels_everything():
    from pr2_perception.classifier import predict_open_set

    features, labels = _data()
    model = fit_classifier(features, labels, CONFIG)
    assert model.open_set is None
    names, _, _, novelties = predict_open_set(model, features)
    assert names == list(labels) and not novelties.any()
