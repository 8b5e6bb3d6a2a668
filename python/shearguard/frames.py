"""Flights and campaigns as pandas DataFrames: the CLI's own CSV text, parsed.

``simulate`` is ``shearguard simulate --out`` (the trajectory CSV: columns and units as the
file's header says, e.g. ``t_s``, ``height_m``, ``pitch_deg``); ``evaluate`` is
``shearguard evaluate``'s ``metrics.csv``. Both are the CLI's numbers to the last printed digit:
the same Rust code writes the same text, which pandas reads.
"""

from __future__ import annotations

import io
import json
from typing import Any, Sequence

import pandas as pd

from . import _shearguard as _rs
from .envs import resolve_path


def simulate(scenario: str = "paper-severe", controller: str = "procedure", *,
             warning: str = "fixed", rta: bool = True, seed: int | None = None,
             with_summary: bool = False) -> pd.DataFrame | tuple[pd.DataFrame, dict[str, Any]]:
    """Fly ``controller`` (``NAME[:ARGS]``, as ``--controller``) through ``scenario``.

    Returns the trajectory DataFrame (one row per 0.01 s integration step; SI and degrees as
    the column names say), and with ``with_summary=True`` also the ``--json`` summary dict.
    """
    csv, summary = _rs.simulate(resolve_path(scenario), controller, warning=warning, rta=rta, seed=seed)
    df = pd.read_csv(io.StringIO(csv))
    if with_summary:
        return df, json.loads(summary)
    return df


def evaluate(suite: str, controllers: Sequence[str] | str, *, warning: str = "fixed",
             rta: bool = True, jobs: int = 0, shard: str | None = None,
             seeds_per_case: int = 1, draws: int | None = None,
             with_summary: bool = False) -> pd.DataFrame | tuple[pd.DataFrame, str]:
    """Run a campaign (``shearguard evaluate``): the ``metrics.csv`` rows as a DataFrame.

    ``controllers``: specs (a list, or one comma-separated string); ``shard``: ``"I/N"``;
    ``draws``: fly N draws of the suite as a training distribution. ``with_summary=True`` also
    returns the summary markdown (without the timing block).
    """
    if isinstance(controllers, str):
        controllers = [c for c in controllers.split(",") if c]
    csv, md = _rs.evaluate(resolve_path(suite), list(controllers), warning=warning, rta=rta, jobs=jobs,
                           shard=shard, seeds_per_case=seeds_per_case, draws=draws)
    df = read_metrics(csv)
    if with_summary:
        return df, md
    return df


def read_metrics(csv_text_or_path: str) -> pd.DataFrame:
    """``metrics.csv`` (text or a path) as a DataFrame (empty fields are missing values)."""
    src: Any = io.StringIO(csv_text_or_path) if "\n" in csv_text_or_path else csv_text_or_path
    return pd.read_csv(src, keep_default_na=False, na_values=[""])
