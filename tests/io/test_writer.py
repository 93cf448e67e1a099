"""The bag writer's MCAP storage writes rosbags' bytes exactly."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin

from conesim.io import ros
from conesim.io.writer import TOPICS, _Writer


def _write(cls, folder, compression: bool) -> bytes:
    rng = np.random.default_rng(5)
    w = cls(folder / "bag", version=9, storage_plugin=StoragePlugin.MCAP)
    if compression:
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    w.open()
    topics = ["/velodyne_points", "/odom", "/tf", "/cmd", "/camera/image_raw/compressed"]
    conns = [w.add_connection(t, TOPICS[t], typestore=ros.typestore()) for t in topics]
    # small messages and 50-300 kB ones: several chunks, one message over a chunk
    for i in range(400):
        k = int(rng.integers(0, len(conns)))
        n = int(rng.integers(0, 300_000)) if k == 0 else int(rng.integers(0, 400))
        t_ns = 1_000_000 * i - int(rng.integers(0, 5_000_000))  # log times out of order
        w.write(conns[k], max(t_ns, 0), rng.integers(0, 256, n, dtype=np.uint8).tobytes())
    w.write(conns[1], 10**9, bytes(2**20 + 7))
    w.close()
    return (folder / "bag" / "bag.mcap").read_bytes()


@pytest.mark.parametrize("compression", [False, True])
def test_mcap_storage_writes_rosbags_bytes(tmp_path, compression):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    ref = _write(Writer, tmp_path / "a", compression)
    assert _write(_Writer, tmp_path / "b", compression) == ref
    assert (tmp_path / "a" / "bag" / "metadata.yaml").read_bytes() == (
        tmp_path / "b" / "bag" / "metadata.yaml"
    ).read_bytes()
