"""
Recover a bag whose recorder died (no metadata.yaml, MCAP without summary) into a new bag.

Usage: ``python -m tractor_trailer_ros.bag.recover BROKEN_BAG_DIR NEW_BAG_DIR``. Every complete
message up to the last flush is copied, byte for byte, into a properly closed rosbag2 bag.
"""

import sys
from typing import Dict, List, Optional

from .reader import _mcap_files, BagError
from .writer import BagWriter


def recover(src: str, dst: str) -> Dict[str, int]:
    """Copy the readable messages of ``src`` into a new bag ``dst``; return counts per topic."""
    from pathlib import Path

    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    files = _mcap_files(Path(src))
    if not files:
        raise BagError(f'{src}: no .mcap file to recover')
    out = BagWriter(Path(dst))
    for f in files:
        schemas, channels = {}, {}
        try:
            with open(f, 'rb') as fh:
                for rec in StreamReader(fh, emit_chunks=False).records:
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        channels[rec.id] = rec
                    elif isinstance(rec, Message):
                        ch = channels[rec.channel_id]
                        out.add_topic(ch.topic, schemas[ch.schema_id].name)
                        out.write(ch.topic, rec.log_time, rec.data)
        except (McapError, EOFError, ValueError, KeyError, AssertionError):
            pass  # cut off: keep what came before
    return out.close()


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point: one line on error, exit code 1."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print('usage: python -m tractor_trailer_ros.bag.recover BROKEN_BAG NEW_BAG',
              file=sys.stderr)
        return 1
    try:
        counts = recover(args[0], args[1])
    except (BagError, OSError) as exc:
        print(f'recover: error: {exc}', file=sys.stderr)
        return 1
    for topic, n in counts.items():
        print(f'{topic}: {n} messages')
    return 0


if __name__ == '__main__':
    sys.exit(main())
