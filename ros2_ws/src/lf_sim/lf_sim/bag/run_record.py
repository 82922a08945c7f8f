"""The run in the bag: its resolved world and the control law's parameters (docs/BAGS.md).

The recorder writes them as the MCAP metadata record ``lf_sim`` (keys `KEYS`) and mirrors them
in ``metadata.yaml``'s ``custom_data`` (keys ``lf_sim.<key>``), so a bag copied anywhere is
analysed with no other file. ``world_description`` is `lf_sim.model.world_description` text
with the run's parameters inlined; ``parameters`` is a ROS 2 parameters file (section ``/**``)
of those parameters, for ``--params-file``. Bags without the record have neither.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from lf_sim.bag.reader import BagError, BagReader, read_metadata

if TYPE_CHECKING:                      # the control law is imported only where it is needed
    from lf_nav.core.params import Params

__all__ = ["RECORD", "KEYS", "run_record", "custom_data", "read_run_record", "embedded_world"]

RECORD = "lf_sim"
KEYS = ("world_description", "parameters")
_PREFIX = RECORD + "."


def run_record(world: Any, params: "Params") -> dict[str, str]:
    """The record of a run of ``world`` with the control law's ``params``."""
    from lf_nav.params_file import params_file_text
    from lf_sim.model.world_description import describe_world
    values = {f.name: float(getattr(params, f.name)) for f in dataclasses.fields(params)}
    return {"world_description": describe_world(world, params),
            "parameters": params_file_text({"/**": values})}


def custom_data(record: Mapping[str, str]) -> dict[str, str]:
    """The ``metadata.yaml`` ``custom_data`` entries that mirror ``record``."""
    return {_PREFIX + k: record[k] for k in KEYS if k in record}


def read_run_record(bag: str | os.PathLike) -> dict[str, str]:
    """The record of a bag: the MCAP's ``lf_sim`` metadata record, else the ``custom_data``
    of its ``metadata.yaml``; empty for a bag recorded without a world (or before)."""
    with BagReader(bag) as reader:
        record = reader.metadata_records().get(RECORD, {})
    if record:
        return {k: record[k] for k in KEYS if k in record}
    if not Path(bag).is_dir():
        return {}
    try:
        custom = read_metadata(bag).get("custom_data") or {}
    except BagError:
        return {}
    return {k[len(_PREFIX):]: str(v) for k, v in custom.items()
            if k.startswith(_PREFIX) and k[len(_PREFIX):] in KEYS}


def embedded_world(bag: str | os.PathLike) -> Any:
    """The `World` stored in the bag, or None (raises `WorldError` when it is broken)."""
    from lf_sim.model.world_description import world_from_description
    text = read_run_record(bag).get("world_description")
    return None if not text else world_from_description(text, source=f"{bag} (stored world)")
