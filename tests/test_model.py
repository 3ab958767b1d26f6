"""Hand model files: the default loads; bad files name the offending key."""

import tomllib

import numpy as np
import pytest

from handposture.errors import ModelFileError
from handposture.model import FINGER_NAMES, load_hand_model


def test_default_model_equals_spec_file(model, spec_dir):
    spec = load_hand_model(spec_dir / "hand_default.toml")
    np.testing.assert_array_equal(spec.lengths_m, model.lengths_m)
    np.testing.assert_array_equal(spec.markers_hand_m, model.markers_hand_m)
    assert [f.name for f in model.fingers] == list(FINGER_NAMES)
    assert model.finger("index").lengths_m[0] == pytest.approx(0.090)
    assert np.degrees(model.finger("thumb").abduction_rad).tolist() == pytest.approx([-70.0, -25.0])


def _write(tmp_path, text):
    path = tmp_path / "hand.toml"
    path.write_text(text)
    return path


def _assert_refused_naming_key(tmp_path, default_text, old, new, key, what):
    """The default model with ``old`` replaced by ``new`` is refused, the error naming ``key`` and the
    file, its message matching ``what``."""
    assert old in default_text
    path = _write(tmp_path, default_text.replace(old, new, 1))
    with pytest.raises(ModelFileError, match=what) as info:
        load_hand_model(path)
    assert info.value.key == key
    assert key in str(info.value) and str(path) in str(info.value)


@pytest.fixture
def default_text(spec_dir):
    return (spec_dir / "hand_default.toml").read_text()


@pytest.mark.parametrize(
    ("old", "new", "key", "what"),
    [
        ("lengths = [0.090, 0.040, 0.025, 0.020]", "lengths = [0.090, 0.040, 0.025]",
         "fingers.index.lengths", "shape"),
        ("lengths = [0.090, 0.040, 0.025, 0.020]", "lengths = [0.090, -0.040, 0.025, 0.020]",
         "fingers.index.lengths", "positive"),
        ("abduction = [-22.0, 0.0]", "abduction = [0.0, -22.0]", "fingers.index.abduction", "inverted"),
        ("tip_radius = 0.007", "tip_radius = 0.0", "glove.tip_radius", "positive"),
        ("tip_color = [0, 200, 220]", "tip_color = [0, 300, 220]", "fingers.middle.tip_color", "0..255"),
        ("marker_radius = 0.005\n", "", "palm.marker_radius", "missing"),
        ("flexion = [[-15.0, 90.0], [0.0, 110.0]]\ntip_color = [30, 200, 60]",
         "flexion = [[-15.0, 90.0], [110.0, 0.0]]\ntip_color = [30, 200, 60]",
         "fingers.ring.flexion[1]", "inverted"),
        ("rest_abduction = 20.0", "rest_abduction = 50.0", "fingers.little.rest_abduction", "outside"),
    ],
)
def test_bad_model_names_the_key(tmp_path, default_text, old, new, key, what):
    _assert_refused_naming_key(tmp_path, default_text, old, new, key, what)


def test_missing_finger_and_collinear_markers(tmp_path, default_text):
    data = tomllib.loads(default_text)
    del data["fingers"]["ring"]
    text = default_text.split("[fingers.ring]")[0] + "[fingers.little]" + \
        default_text.split("[fingers.little]")[1]
    with pytest.raises(ModelFileError) as info:
        load_hand_model(_write(tmp_path, text))
    assert info.value.key == "fingers.ring"
    text = default_text.replace("[0.060, -0.012, -0.025]", "[0.110, -0.012, 0.026]")
    with pytest.raises(ModelFileError, match="scalene") as info:
        load_hand_model(_write(tmp_path, text.replace("[0.070, -0.012, 0.022]", "[0.070, -0.012, 0.022]")))
    # An equilateral-ish (two equal sides) triangle is rejected.
    iso = default_text.replace("[[0.030, -0.012, 0.018], [0.070, -0.012, 0.022], [0.060, -0.012, -0.025]]",
                               "[[0.0, -0.012, 0.0], [0.04, -0.012, 0.0], [0.02, -0.012, 0.03]]")
    with pytest.raises(ModelFileError, match="scalene"):
        load_hand_model(_write(tmp_path, iso))


def test_not_toml_and_missing_file(tmp_path):
    with pytest.raises(ModelFileError, match="not valid TOML"):
        load_hand_model(_write(tmp_path, "this is = = not toml"))
    with pytest.raises(ModelFileError, match="not found"):
        load_hand_model(tmp_path / "nope.toml")


@pytest.mark.parametrize(
    ("old", "new", "key", "what"),
    [
        ("lengths = [0.090, 0.040, 0.025, 0.020]", "lengths = [900.0, 0.040, 0.025, 0.020]",
         "fingers.index.lengths", "within 0.005..0.15 m"),
        ("lengths = [0.090, 0.040, 0.025, 0.020]", "lengths = [0.090, 0.040, 0.025, 0.002]",
         "fingers.index.lengths", "within 0.005..0.15 m"),
        ("lengths = [0.090, 0.040, 0.025, 0.020]", "lengths = [0.090, true, 0.025, 0.020]",
         "fingers.index.lengths", "boolean"),
        ("abduction = [-22.0, 0.0]", "abduction = [-100000.0, 0.0]", "fingers.index.abduction",
         "within -180..180 degrees"),
        ("flexion = [[-15.0, 90.0], [0.0, 110.0]]\ntip_color = [30, 200, 60]",
         "flexion = [[-15.0, 90.0], [0.0, 100000.0]]\ntip_color = [30, 200, 60]",
         "fingers.ring.flexion", "within -180..180 degrees"),
        ("tip_radius = 0.007", "tip_radius = 7.0", "glove.tip_radius", "within 0.001..0.03 m"),
        ("phalanx_radius = 0.009", "phalanx_radius = true", "glove.phalanx_radius", "finite number"),
        ("marker_radius = 0.005", "marker_radius = 0.0001", "palm.marker_radius", "within 0.001..0.03 m"),
        ("[0.060, -0.012, -0.025]", "[60.0, -0.012, -0.025]", "palm.markers", "within 0..0.25 m"),
        ("[0.060, -0.012, -0.025]", "[true, -0.012, -0.025]", "palm.markers", "boolean"),
    ],
)
def test_absurd_hand_values_are_refused(tmp_path, default_text, old, new, key, what):
    """Issue 14: a 900 m finger, `true` as a length and a 100000 degree limit were accepted."""
    _assert_refused_naming_key(tmp_path, default_text, old, new, key, what)
