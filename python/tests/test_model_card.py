"""The bundled model's card (models/default/MODEL.md) as the Hugging Face hub reads it: YAML
front matter with the fields the hub uses, metric values that are the ones measured in the
card's tables, configs without machine paths, and one parameter count that MODEL.md,
docs/model.md and `treemesh inspect-model` agree on (with and without the fixed basis)."""
import json
import os
import re
import subprocess

import yaml

SRC = os.environ.get("TREEMESH_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
CLI = os.environ.get("TREEMESH_CLI", "treemesh")
MODEL = os.path.join(SRC, "models", "default")


def card():
    with open(os.path.join(MODEL, "MODEL.md")) as f:
        text = f.read()
    assert text.startswith("---\n"), "the hub reads metadata only from front matter at the very start"
    end = text.index("\n---\n", 4)
    return yaml.safe_load(text[4:end]), text[end + 5:]


def table_row(body, prefix):
    """The cells of the one table row of the card body that starts with `prefix`."""
    rows = [line for line in body.splitlines() if line.startswith(prefix)]
    assert len(rows) == 1, (prefix, rows)
    return [c.strip() for c in rows[0].strip().strip("|").split("|")]


def test_front_matter_has_the_hub_fields():
    meta, body = card()
    assert meta["license"] == "cc-by-sa-4.0" and "CC-BY-SA-4.0" in body
    assert meta["library_name"] == "treemesh"
    assert "treemeshgpt" in meta["tags"] and meta["datasets"] and meta["metrics"]
    results = {r["dataset"]["split"]: {m["name"]: m["value"] for m in r["metrics"]}
               for r in meta["model-index"][0]["results"]}
    # Each value is the one in the card's own tables (the medians of the bench quality runs,
    # the final validation loss), not a number of its own.
    for split, count in (("eval", 132), ("synthetic-held-out", 200)):
        values = results[split]
        cells = table_row(body, f"| median ({count}) | treemesh |")
        assert float(cells[2]) == values["median Chamfer distance (mean nearest-sample distance, not squared; unit bounding-box diagonal)"]
        assert float(cells[4]) == values["median normal consistency (NC)"]
        assert float(cells[5]) == values["median |NC|"]
        assert float(cells[7]) == values["median generated faces"]
    closed = table_row(body, "| mean (200) | treemesh |")[9]
    assert float(closed.rstrip("%")) == results["synthetic-held-out"]["closed (watertight and manifold) outputs, percent"]
    val = results["synthetic-val"]["validation loss (CE z + y + x, nats per position)"]
    assert f"| {val:.3f} |" in body


def test_configs_hold_no_machine_paths():
    for name in ("config.json", "config_stage3.json", "config_stage4.json", "config_stage5.json",
                 "config_stage6.json"):
        with open(os.path.join(MODEL, name)) as f:
            cfg = json.load(f)
        for key, value in cfg.items():
            assert not (isinstance(value, str) and (value.startswith("/") or value.startswith("~"))), (name, key, value)


def test_one_parameter_count_everywhere():
    for weights in ("model.tmw", "model.safetensors"):
        out = subprocess.run([CLI, "inspect-model", "--json", os.path.join(MODEL, weights)], check=True,
                             capture_output=True, text=True).stdout
        j = json.loads(out)
        assert j["valid"] and j["parameters"] == 7509058 and j["elements"] == 7509058 + 72, weights
    text = subprocess.run([CLI, "inspect-model", os.path.join(MODEL, "model.safetensors")], check=True,
                          capture_output=True, text=True).stdout
    assert "7509058 (7.51 M) trainable; 7509130 with the fixed PointEmbed basis" in text
    _, body = card()
    assert "7,509,058 parameters (7.51 M; 7,509,130 with the fixed 72-value PointEmbed basis" in body
    with open(os.path.join(SRC, "docs", "model.md")) as f:
        model_md = f.read()
    assert "| `small-cpu` | 256 | 6 | 4 x 64 | 128 | 128 | 7 | 7,509,058 (7.51 M)" in model_md
    assert "the bundled model: 7,509,130" in model_md
    with open(os.path.join(SRC, "README.md")) as f:
        readme = f.read()
    # Every parameter count the README gives for the bundled model is this one.
    assert re.findall(r"([\d.]+) M parameters", readme) == ["7.51"]
