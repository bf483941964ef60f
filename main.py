"""Entry point: ``python main.py --world W --driver D [...]`` or ``python main.py bench|emulate ...``."""

import sys

from app.cli.main import main

if __name__ == "__main__":
    sys.exit(main())
