"""Reading the colour-index maps (rerun SegmentationImage) back from an .rrd table."""

from __future__ import annotations

import numpy as np
import pyarrow as pa


def seg_images(tbl: pa.Table) -> list[np.ndarray]:
    """The uint8 class-index images of a SegmentationImage table, one per row, (height, width)."""
    out = []
    for i in range(tbl.num_rows):
        fmt = tbl.column("SegmentationImage:format")[i].as_py()[0]
        raw = tbl.column("SegmentationImage:buffer")[i].values[0].values.to_numpy(zero_copy_only=False)
        out.append(np.asarray(raw, dtype=np.uint8).reshape(fmt["height"], fmt["width"]))
    return out
