"""
Recover a bag whose recorder died (no metadata.yaml, MCAP without summary) into a new bag.

Usage: ``python -m tractor_trailer_ros.bag.recover BROKEN_BAG_DIR NEW_BAG_DIR``. Every complete
message up to the last flush is copied, byte for byte, into a properly closed rosbag2 bag.
"""

from pathlib import Path
import sys
from typing import Any, Dict, List, Optional

from .reader import _mcap_files, BagError, mcap_messages
from .writer import BagWriter


def recover(src: str, dst: str) -> Dict[str, int]:
    """Copy the readable messages of ``src`` into a new bag ``dst``; return counts per topic."""
    files = _mcap_files(Path(src))
    if not files:
        raise BagError(f'{src}: no .mcap file to recover')
    found = []
    for f in files:
        status: Dict[str, Any] = {}
        found += list(mcap_messages(f, status))
    if not found:
        raise BagError(f'{src}: no readable message in {len(files)} .mcap file(s); '
                       'nothing written')
    out = BagWriter(Path(dst))
    for topic, msgtype, _, t_ns, data in found:
        out.add_topic(topic, msgtype)
        out.write(topic, t_ns, data, msgtype)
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
