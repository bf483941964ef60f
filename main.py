"""Entry point: ``python main.py --world W --driver D [...]`` or ``python main.py bench|emulate ...``."""

import os
import sys

# Rerun warns at every session's end that the live recording has no footer index; sessions leave it out on
# purpose (Rerun would hold it in memory) and compaction writes it (app/recording/recorder.py). Set before rerun
# is imported; a RUST_LOG of the user's own wins.
os.environ.setdefault("RUST_LOG", "warn,re_log_encoding::rrd::file_sink=error")

from app.cli.main import main

if __name__ == "__main__":
    sys.exit(main())
