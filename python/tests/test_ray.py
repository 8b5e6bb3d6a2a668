"""Ray on a local instance: sharded campaigns merged into the single-process result, errors
from tasks, and the Tune recipe over the Rust trainer's seeds."""

from __future__ import annotations

import pandas as pd
import pytest

import ray  # pinned in python/requirements.txt: a missing Ray fails, it does not skip

import shearguard as sg
import shearguard.ray as sgray

from conftest import ROOT, cli_binary


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             configure_logging=False)
    yield
    ray.shutdown()


def test_sharded_campaign_equals_the_single_process_run(local_ray):
    whole, md = sg.evaluate("F", ["pid", "procedure"], jobs=1, with_summary=True)
    merged, md_merged = sgray.evaluate("F", ["pid", "procedure"], shards=3, with_summary=True)
    pd.testing.assert_frame_equal(merged, whole, check_exact=True)
    assert md_merged == md


def test_an_error_in_a_task_reaches_the_caller(local_ray):
    with pytest.raises(sg.ShearguardError, match=r"shard 0/2: .*missing-policy\.onnx"):
        sgray.evaluate("F", ["onnx:missing-policy.onnx"], shards=2)


def test_tune_recipe_runs_the_rust_trainer_per_seed(local_ray, tmp_path):
    binary = cli_binary()
    assert binary.is_file(), f"no release binary at {binary}"
    grid = sgray.tune_trainer(str(binary), seeds=[1, 2], steps=4096,
                              switches={"scenario": "paper-nominal", "eval-every": 1000},
                              cwd=str(ROOT))
    assert not grid.errors, grid.errors
    df = grid.get_dataframe()
    assert sorted(df["config/seed"]) == [1, 2]
    assert (df["global_step"] == 4096).all()
    assert df["mean_meta"].notna().all()


def test_a_case_that_fails_inside_a_task_reaches_the_caller_with_its_case_id(local_ray, tmp_path):
    # The second case cannot resolve (a negative downdraft): the error is raised inside the Ray
    # task flying that case's shard, and names the shard, the case and the field.
    suite = tmp_path / "bad-case.toml"
    suite.write_text(
        'name = "bad-case"\ndescription = "one case that cannot resolve"\n'
        'base = "paper-nominal"\n[grid]\nmax_downdraft_mps = [15.0, -5.0]\n'
    )
    with pytest.raises(sg.ShearguardError,
                       match=r"shard \d/2: .*case `w-5`.*wind\[0\]\.max_downdraft_mps"):
        sgray.evaluate(str(suite), ["pid"], shards=2)
