"""Run tags end to end in the library: RunInfo checks them, the bench configuration's
``[run] tags`` gives them, the writer stores them as the root attribute ``tags``, the reader
gives them back (none for files written before), a stored value that is no tag is a
structural problem, and inspect's summary carries them."""

from __future__ import annotations

import dataclasses

import h5py
import numpy as np
import pytest

from torsionlab.acquisition.channels import MAX_TAG_LENGTH, RunInfo, SampledChannel, checked_tag
from torsionlab.acquisition.runfile import format as fmt
from torsionlab.acquisition.runfile.inspection import inspect_run
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import RunWriter
from torsionlab.errors import ConfigError, RunFileError

from support.bench import config

ACC = SampledChannel(name="acc", fs=100.0, unit="m/s^2", quantity="acceleration")
SENSOR = '[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = 100.0\n'


def _run(path, info):
    with RunWriter(path, [ACC], info=info) as writer:
        writer.append_samples("acc", 0.0, np.zeros(100))
    return path


@pytest.mark.parametrize(
    "tag", ["gear3", "hot", "torque=150Nm", "T:90", "a.b-c_d", "x" * MAX_TAG_LENGTH]
)
def test_a_tag_is_letters_digits_and_a_few_signs(tag):
    assert checked_tag("tag", tag) == tag


@pytest.mark.parametrize(
    "tag", ["", "hot gear", "x" * (MAX_TAG_LENGTH + 1), "ümlaut", "a/b", "a\nb", 3, None]
)
def test_anything_else_is_refused_naming_it(tag):
    with pytest.raises(ValueError, match=r"must be 1 to 64 letters, digits, '_'"):
        checked_tag("tag", tag)


def test_run_info_checks_its_tags_and_keeps_each_once():
    assert RunInfo(tags=["b", "a", "b"]).tags == ("b", "a")
    with pytest.raises(ValueError, match="tag='two words'"):
        RunInfo(tags=("ok", "two words"))
    with pytest.raises(ValueError, match="not one text"):
        RunInfo(tags="hot")


def test_annotated_adds_notes_as_lines_and_tags_after_its_own():
    info = RunInfo(notes="from the config", tags=("gear3",))
    more = info.annotated(notes=["first", "", "second"], tags=["hot", "gear3"])
    assert more.notes == "from the config\nfirst\nsecond" and more.tags == ("gear3", "hot")
    assert RunInfo().annotated(notes=["only"]).notes == "only"
    assert info.annotated() == info
    with pytest.raises(ValueError, match="tag='no good'"):
        info.annotated(tags=["no good"])


def test_tags_round_trip_through_the_run_file(tmp_path, run_info):
    info = dataclasses.replace(run_info, tags=("gear3", "torque=150Nm", "hot"))
    path = _run(tmp_path / "run.h5", info)
    with h5py.File(path) as f:
        assert [t.decode() if isinstance(t, bytes) else t for t in f.attrs[fmt.TAGS]] == [
            "gear3",
            "torque=150Nm",
            "hot",
        ]
    with open_run(path) as run:
        assert run.metadata.info == info


def test_a_run_without_tags_stores_an_empty_list(tmp_path):
    path = _run(tmp_path / "run.h5", RunInfo())
    with h5py.File(path) as f:
        assert list(f.attrs[fmt.TAGS]) == []
    with open_run(path) as run:
        assert run.metadata.info.tags == ()


def test_a_file_written_before_tags_existed_reads_as_no_tags(tmp_path):
    path = _run(tmp_path / "run.h5", RunInfo(tags=("hot",)))
    with h5py.File(path, "r+") as f:
        del f.attrs[fmt.TAGS]
    with open_run(path) as run:
        assert run.metadata.info.tags == () and run.problems == []


@pytest.mark.parametrize(
    ("stored", "problem"),
    [
        (np.array(["hot", "two words"], dtype=h5py.string_dtype()), "tag='two words' must be"),
        (np.array([1, 2]), "root attribute 'tags' holds int64, not text"),
    ],
)
def test_a_stored_value_that_is_no_tag_is_a_structural_problem(tmp_path, stored, problem):
    path = _run(tmp_path / "run.h5", RunInfo())
    with h5py.File(path, "r+") as f:
        f.attrs[fmt.TAGS] = stored
    with pytest.raises(RunFileError, match="corrupt run file"):
        open_run(path)
    summary = inspect_run(path)
    assert any(problem in p for p in summary.problems), summary.problems
    assert summary.metadata.info.tags == (("hot",) if stored.dtype.kind == "O" else ())


def test_a_single_text_tag_reads_as_one_tag(tmp_path):
    path = _run(tmp_path / "run.h5", RunInfo())
    with h5py.File(path, "r+") as f:
        f.attrs[fmt.TAGS] = "hot"
    with open_run(path) as run:
        assert run.metadata.info.tags == ("hot",)


def test_inspect_carries_the_tags(tmp_path):
    path = _run(tmp_path / "run.h5", RunInfo(tags=("gear3", "hot")))
    summary = inspect_run(path)
    assert summary.metadata.info.tags == ("gear3", "hot")
    assert summary.to_dict()["metadata"]["info"]["tags"] == ("gear3", "hot")


# -- the bench configuration's [run] tags ------------------------------------------------


def test_the_run_table_gives_tags(tmp_path):
    bench = config(tmp_path, f'[run]\nnotes = "n"\ntags = ["gear3", "torque=150Nm"]\n{SENSOR}')
    assert bench.info.tags == ("gear3", "torque=150Nm")
    assert config(tmp_path, SENSOR).info.tags == ()


def test_annotated_config_adds_to_the_run_table(tmp_path):
    bench = config(tmp_path, f'[run]\nnotes = "n"\ntags = ["gear3"]\n{SENSOR}')
    more = bench.annotated(notes=["warm"], tags=["hot"])
    assert (more.info.notes, more.info.tags) == ("n\nwarm", ("gear3", "hot"))
    assert more.sensors == bench.sensors and more.text == bench.text


@pytest.mark.parametrize(
    ("value", "field", "message"),
    [
        ('"gear3"', "run.tags", "must be a list of tags"),
        ('["gear3", "two words"]', "run.tags[1]", "tag='two words' must be 1 to 64 letters"),
        ('["gear3", 3]', "run.tags[1]", "tag=3 must be"),
        ('[""]', "run.tags[0]", "tag='' must be"),
        (f'["{"x" * 65}"]', "run.tags[0]", "must be 1 to 64"),
    ],
)
def test_a_bad_tag_in_the_run_table_is_one_line_naming_the_field(tmp_path, value, field, message):
    with pytest.raises(ConfigError) as caught:
        config(tmp_path, f"[run]\ntags = {value}\n{SENSOR}")
    text = str(caught.value)
    assert message in text and text.endswith(f"bench.toml: {field})") and "\n" not in text
