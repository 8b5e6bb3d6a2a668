"""Flights and campaigns as DataFrames: the same numbers as the CLI's files, to the last digit."""

from __future__ import annotations

import json

import pandas as pd
import pytest

import shearguard as sg
from shearguard import _shearguard as rs


@pytest.mark.parametrize("scenario, controller, warning", [
    ("paper-severe", "pid", "fixed"),
    ("paper-nominal", "procedure", "detector"),
    ("approach-low-severe", "onnx:policies/ar-ppo-ops.onnx", "detector"),
])
def test_simulate_is_the_cli_trajectory(cli, tmp_path, scenario, controller, warning):
    out = tmp_path / "t.csv"
    p = cli("simulate", "--scenario", scenario, "--controller", controller, "--warning",
            warning, "--out", str(out), "--json")
    cli_summary = json.loads(p.stdout[: p.stdout.rindex("}") + 1])
    text, summary = rs.simulate(scenario, controller, warning=warning)
    assert text == out.read_text(), "byte-identical CSV"
    df, s = sg.simulate(scenario, controller, warning=warning, with_summary=True)
    pd.testing.assert_frame_equal(df, pd.read_csv(out), check_exact=True)
    assert list(df.columns)[:4] == ["t_s", "north_m", "east_m", "height_m"]
    for k, v in cli_summary.items():
        assert s[k] == v, k


def test_evaluate_is_the_cli_metrics(cli, tmp_path):
    out = tmp_path / "camp"
    cli("evaluate", "--controllers", "pid,procedure", "--suite", "F", "--out", str(out),
        "--no-figures", "--no-progress", "--jobs", "2")
    cli_text = (out / "metrics.csv").read_text()
    text, md = rs.evaluate("F", ["pid", "procedure"], jobs=2)
    assert text == cli_text, "byte-identical metrics.csv"
    df = sg.evaluate("F", "pid,procedure", jobs=2)
    pd.testing.assert_frame_equal(df, sg.read_metrics(str(out / "metrics.csv")),
                                  check_exact=True)
    assert len(df) == 2 * df["case_index"].nunique()
    assert "| pid" in md or "pid" in md


def test_shards_merge_into_the_whole_campaign():
    whole = sg.evaluate("F", ["pid"], jobs=2)
    parts = [sg.evaluate("F", ["pid"], jobs=2, shard=f"{i}/3") for i in range(3)]
    merged = pd.concat(parts).sort_values(["case_index", "controller"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(merged, whole, check_exact=True)


def test_campaign_errors_name_the_file_the_field_or_the_argument(tmp_path):
    suite = tmp_path / "s.toml"
    suite.write_text('name = "x"\n[grid]\nmax_downdraft_mps = "fast"\n')
    with pytest.raises(sg.ShearguardError) as e:
        sg.evaluate(str(suite), ["pid"])
    assert str(suite) in str(e.value)
    with pytest.raises(sg.ShearguardError, match="nosuch"):
        sg.evaluate("F", ["nosuch"])
    with pytest.raises(sg.ShearguardError, match="shard"):
        sg.evaluate("F", ["pid"], shard="3/2")
    with pytest.raises(sg.ShearguardError, match="missing.onnx"):
        sg.simulate("paper-severe", "onnx:missing.onnx")
    with pytest.raises(sg.ShearguardError, match="warning `soon`"):
        sg.simulate("paper-severe", "pid", warning="soon")


def test_evaluate_draws_are_the_cli_draws(cli, tmp_path):
    out = tmp_path / "draws"
    suite = "scenarios/suites/ops-train.toml"
    cli("evaluate", "--controllers", "procedure", "--suite", suite, "--draws", "12",
        "--warning", "detector", "--out", str(out), "--no-figures", "--no-progress")
    text, _ = rs.evaluate(suite, ["procedure"], warning="detector", draws=12)
    assert text == (out / "metrics.csv").read_text()
