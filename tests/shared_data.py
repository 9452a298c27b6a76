"""Where the real reference files are: ``$AXLEBOX_SHARED_DATA``, else ``../shared/data`` next to
the repository. Tests that need them skip, with the reason, where absent."""

import os
from pathlib import Path

SHARED_DATA = Path(
    os.environ.get("AXLEBOX_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data")
)
