"""Reading an .rrd back in the viz tests (rerun.chunk.RrdReader -> pyarrow tables)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader


def table(store, entity: str, *, static: bool = False) -> pa.Table:
    """All rows of one entity (temporal or static) as one table."""
    chunks = store.stream().filter(content=entity, is_static=static).to_chunks()
    assert chunks, f"no {'static' if static else 'temporal'} chunks for {entity}"
    tables = [pa.Table.from_batches([c.to_record_batch()]) for c in chunks]
    return pa.concat_tables(tables, promote_options="default")


def tensors(tbl: pa.Table) -> list[np.ndarray]:
    """The float32 tensors of a Tensor table, one per row, in their logged shape."""
    out = []
    for cell in tbl.column("Tensor:data").to_pylist():
        item = cell[0]
        out.append(np.asarray(item["buffer"], dtype=np.float32).reshape(item["shape"]))
    return out


def images(tbl: pa.Table) -> list[np.ndarray]:
    """The uint8 RGB images of an Image table, one per row, (height, width, 3)."""
    out = []
    for i in range(tbl.num_rows):
        fmt = tbl.column("Image:format")[i].as_py()[0]
        raw = tbl.column("Image:buffer")[i].values[0].values.to_numpy(zero_copy_only=False)
        out.append(np.asarray(raw, dtype=np.uint8).reshape(fmt["height"], fmt["width"], 3))
    return out


def points(tbl: pa.Table) -> list[np.ndarray]:
    """Points2D positions, one (N, 2) array per row."""
    return [
        np.asarray(p, dtype=np.float32).reshape(-1, 2) for p in tbl.column("Points2D:positions").to_pylist()
    ]


def scalars(tbl: pa.Table) -> np.ndarray:
    """Scalars of a one-series table, one per row."""
    return np.array([v[0] for v in tbl.column("Scalars:scalars").to_pylist()])


def open_store(path):
    reader = RrdReader(str(path))
    return reader, reader.store()


def blueprint_views(reader) -> dict[str, tuple[str, str]]:
    """The default blueprint's views: space origin -> (view class, display name)."""
    store = reader.store(store=reader.blueprints()[0])
    views = {}
    for path in store.schema().entity_paths():
        if path.startswith("/view/") and path.count("/") == 2:
            tbl = table(store, path)
            origin = tbl.column("ViewBlueprint:space_origin").to_pylist()[0][0]
            views[origin] = (
                tbl.column("ViewBlueprint:class_identifier").to_pylist()[0][0],
                tbl.column("ViewBlueprint:display_name").to_pylist()[0][0],
            )
    return views
