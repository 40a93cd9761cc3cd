"""``python -m tractor_trailer_ros.analysis BAG``."""

import sys

from .cli import main

sys.exit(main())
