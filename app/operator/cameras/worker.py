"""Render process entry point: ``python -m app.operator.cameras.worker FD RENDERER QUALITY NICENESS PIXELS``."""

import sys

from app.operator.cameras.render import worker_main

if __name__ == "__main__":
    worker_main(int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]))
