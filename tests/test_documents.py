"""The JSON of every command is its document's ``to_dict()`` (issue 11): the schema is
``flexbarrier/documents.py`` and cannot drift from it.

References: the golden files of tests/golden/ (the JSON of each command on the bundled examples,
taken before the layout move), read back through the document classes.
"""

import json
from pathlib import Path

import pytest

from flexbarrier.documents import ABSENT, DOCUMENTS, SelectDocument, SimulateDocument
from reliability.results import Result

GOLDEN = Path(__file__).resolve().parent / "golden"
PROVENANCE = {"wall_time_s": 0.0}      # stripped from the golden files


@pytest.mark.parametrize("path", sorted(GOLDEN.glob("*.json")), ids=lambda p: p.stem)
def test_every_golden_json_is_a_document(path):
    golden = json.loads(path.read_text())
    cls = DOCUMENTS[path.stem.split("_")[0]]
    keys = cls.keys()
    doc = dict(golden, provenance=PROVENANCE) if "provenance" in keys else golden
    assert cls(**doc).to_dict() == doc
    # written in the schema's order
    assert list(cls(**doc).to_dict()) == [k for k in keys if k in doc]


def test_an_undeclared_key_is_refused():
    golden = json.loads((GOLDEN / "simulate_a2.json").read_text())
    with pytest.raises(TypeError, match="new_key"):
        SimulateDocument(**golden, provenance=PROVENANCE, new_key=1)


def test_absent_keys_are_left_out_and_none_is_null():
    golden = json.loads((GOLDEN / "select_a2.json").read_text())
    doc = SelectDocument(**dict(golden, selected=None, provenance=PROVENANCE))
    d = doc.to_dict()
    assert d["selected"] is None and "undefined" not in d
    # no barrier qualifying is an answer the selection found, not a failure to compute one
    assert doc.undefined is ABSENT and doc.status == "none qualifies" and doc.success


def test_documents_are_of_the_result_family():
    golden = json.loads((GOLDEN / "simulate_a2.json").read_text())
    doc = SimulateDocument(**golden, provenance=PROVENANCE)
    assert isinstance(doc, Result) and doc.status == "complete" and doc.success
    stopped = SimulateDocument(**golden, provenance=PROVENANCE, stopped={"reason": "time", "message": "stopped"})
    assert stopped.status == "stopped" and stopped.message == "stopped" and stopped.success
