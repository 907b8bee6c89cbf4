"""What a user sees when a file given as a model is not one: the file's fault, in words
(never numpy's advice to unpickle it), and what a model file records of its origin."""

import io
import zipfile

import numpy as np
import pytest

import derrt
from derrt.models import load, pretrained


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


def test_a_model_file_records_its_format_and_a_saved_copy_loads_the_same(tmp_path):
    model = pretrained("narrow_passage_hmm")
    model.save(tmp_path / "m.npz")
    again = load(tmp_path / "m.npz")
    assert again.steering_ == model.steering_
    for name, value in vars(model.params_).items():
        np.testing.assert_array_equal(getattr(again.params_, name), value)
