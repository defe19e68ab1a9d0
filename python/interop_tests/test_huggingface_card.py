"""models/default/MODEL.md as the `huggingface_hub` package from PyPI reads it, offline: its
ModelCard.load parses the front matter and the model-index without a warning, into
ModelCardData and EvalResults that carry every field the hub shows, and writing the card back
gives the same metadata. The structure is checked, not the numbers (test_model_card.py checks
those against the card's own tables)."""
import os
import warnings

import pytest
import yaml

from conftest import MODEL, need

CARD = os.path.join(MODEL, "MODEL.md")
os.environ["HF_HUB_OFFLINE"] = "1"  # read when huggingface_hub is first imported


def front_matter():
    with open(CARD) as f:
        text = f.read()
    return yaml.safe_load(text[4:text.index("\n---\n", 4)])


@pytest.fixture(scope="module")
def card():
    hub = need("huggingface_hub")
    assert need("huggingface_hub.constants").HF_HUB_OFFLINE, "the card must load with the hub unreachable"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the hub warns (and drops eval results) on an invalid model-index
        return hub.ModelCard.load(CARD)


def test_card_data_has_the_hub_fields(card):
    hub = need("huggingface_hub")
    d = card.data
    assert isinstance(d, hub.ModelCardData)
    assert d.license == "cc-by-sa-4.0" and d.library_name == "treemesh"
    assert "treemeshgpt" in d.tags and d.datasets and d.metrics
    assert d.model_name == front_matter()["model-index"][0]["name"]
    assert card.text.lstrip().startswith("# ") and "---" not in card.text.splitlines()[0]


def test_model_index_parses_into_eval_results(card):
    hub = need("huggingface_hub")
    results = card.data.eval_results
    want = sum(len(r["metrics"]) for r in front_matter()["model-index"][0]["results"])
    assert results and len(results) == want
    for r in results:
        assert isinstance(r, hub.EvalResult)
        assert r.task_type == "mesh-generation" and r.task_name
        assert r.dataset_type and r.dataset_name and r.dataset_split
        assert r.metric_type and r.metric_name
        assert isinstance(r.metric_value, (int, float)) and not isinstance(r.metric_value, bool)
    # every dataset of the results is one the card lists
    assert {r.dataset_type for r in results} <= set(card.data.datasets)


def test_card_round_trips_through_the_hub(card):
    hub = need("huggingface_hub")
    # the hub's own serialization of what it parsed is the card's YAML, field for field
    assert card.data.to_dict() == front_matter()
    again = hub.ModelCard(str(card))
    assert again.data.to_dict() == card.data.to_dict() and again.text == card.text
