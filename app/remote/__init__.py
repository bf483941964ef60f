"""Remote operation over Zenoh: ``python main.py serve`` (the simulator with the ``remote`` driver, publishing state,
feedback, events and camera frames) and ``python main.py station`` (the operator side running any driver). The
wire format lives in :mod:`app.core.remote`; the server's driver in :mod:`drivers.remote`; docs/remote.md."""
