"""What a user sees when a file given as a model is not one: the file's fault, in words
(never numpy's advice to unpickle it), and what a model file records of its origin."""

import io
import json
import zipfile

import numpy as np
import pytest

import derrt
from derrt.models import load, pretrained
from derrt.models.files import MODEL_FORMAT


def _pickled_archive(path):
    buffer = io.BytesIO()
    np.save(buffer, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("weights.npy", buffer.getvalue())


@pytest.mark.parametrize("make, says", [
    (lambda p: p.write_bytes(np.random.default_rng(0).bytes(4096)), r"not an \.npz archive"),
    (lambda p: p.write_text("hello, I am a text file\n"), r"not an \.npz archive"),
    (lambda p: p.write_bytes(b""), r"not an \.npz archive"),
    (_pickled_archive, "pickled data"),
    (lambda p: np.savez(p, weights=np.zeros(3)), "without derrt's header"),
    (lambda p: p.mkdir(), "is a folder"),
    (lambda p: None, "no such file"),
])
def test_a_file_that_is_not_a_model_is_named_and_explained(tmp_path, make, says):
    path = tmp_path / "model.npz"
    make(path)
    with pytest.raises(derrt.InvalidInputError, match=says) as error:
        load(path)
    assert str(path) in str(error.value) and "allow_pickle" not in str(error.value)


def test_every_shipped_model_names_the_recipe_that_made_it():
    from derrt.models.training import RECIPES

    for name in pretrained():
        model = pretrained(name)
        assert model.recipe_ == name and name in RECIPES
        assert model.steering_.k == RECIPES[name].steering["k"]


def test_a_model_file_records_its_format_recipe_and_version_and_a_saved_copy_loads_the_same(tmp_path):
    model = pretrained("narrow_passage_hmm")
    model.save(tmp_path / "m.npz")
    again = load(tmp_path / "m.npz")
    assert again.steering_ == model.steering_ and again.recipe_ == "narrow_passage_hmm"
    for name, value in vars(model.params_).items():
        np.testing.assert_array_equal(getattr(again.params_, name), value)
    with np.load(tmp_path / "m.npz") as f:
        header = json.loads(str(f["derrt_header"]))
    assert header["format"] == MODEL_FORMAT and header["derrt_version"] == derrt.__version__
    assert header["recipe"] == "narrow_passage_hmm"
    assert again.derrt_version_ == derrt.__version__
    assert model.trained_on_ is None and header["trained_on"] is None   # shipped before it was recorded


def test_a_model_records_what_train_trained_it_on_and_a_bad_record_is_refused(tmp_path):
    from derrt.models.training import train

    traces = derrt.collect_traces("narrow_passage", 3, max_samples=1500, n_jobs=1, progress=False)
    traces.save(tmp_path / "t.npz")
    model, _ = train("narrow_passage_hmm", tmp_path / "m.npz", traces_in=tmp_path / "t.npz", progress=False)
    want = {"recipe": "narrow_passage_hmm", "traces": "narrow_passage", "split": "train", "n_traces": 3,
            "max_samples": 1500, "maps": None, "from_traces": str(tmp_path / "t.npz")}
    assert model.trained_on_ == want and load(tmp_path / "m.npz").trained_on_ == want
    with np.load(tmp_path / "m.npz") as f:
        arrays = {k: f[k] for k in f.files}
    header = json.loads(str(arrays.pop("derrt_header")))
    for bad in ([1, 2], {"maps": {"a": 1}}, {"maps": [[1]]}):
        with open(tmp_path / "bad.npz", "wb") as f:
            np.savez(f, derrt_header=np.array(json.dumps(header | {"trained_on": bad})), **arrays)
        with pytest.raises(derrt.InvalidInputError, match="bad.npz: trained_on must be a dict"):
            load(tmp_path / "bad.npz")
    with open(tmp_path / "old.npz", "wb") as f:   # a file from before either was recorded
        old = {k: v for k, v in header.items() if k not in ("trained_on", "derrt_version")}
        np.savez(f, derrt_header=np.array(json.dumps(old)), **arrays)
    assert load(tmp_path / "old.npz").trained_on_ is None and load(tmp_path / "old.npz").derrt_version_ is None


@pytest.mark.parametrize("path", [3, None, b"m.npz"])
def test_a_path_that_is_no_file_name_is_a_type_error(path):
    with pytest.raises(derrt.InvalidTypeError, match="path of a derrt model file must be a str or os.PathLike"):
        load(path)


def test_a_model_fitted_by_hand_has_no_recipe_and_a_bad_one_is_refused(tmp_path):
    from derrt.envs import narrow_passage
    from derrt.models import HMMSteering

    traces = derrt.collect_traces("narrow_passage", 4, max_samples=1500, n_jobs=1)
    model = HMMSteering(n_states=2, n_iter=5).fit(traces)
    model.save(tmp_path / "m.npz")
    assert load(tmp_path / "m.npz").recipe_ is None
    refitted = pretrained("narrow_passage_hmm").fit(traces)     # a shipped model refitted by hand
    assert refitted.recipe_ is None and refitted.trained_on_ is None
    assert derrt.plan(narrow_passage("test", 0).problem, model=model, max_samples=20).stats.samples == 20
    with np.load(tmp_path / "m.npz") as f:
        arrays = {k: f[k] for k in f.files}
    header = json.loads(str(arrays.pop("derrt_header")))
    with open(tmp_path / "bad.npz", "wb") as f:
        np.savez(f, derrt_header=np.array(json.dumps(header | {"recipe": 7})), **arrays)
    with pytest.raises(derrt.InvalidInputError, match="the recipe must be a name, got 7"):
        load(tmp_path / "bad.npz")
