"""The remote-operation wire protocol (docs/remote.md): key expressions and byte-exact message encodings shared by
the ``remote`` driver (drivers/remote/) and the operator station (app/remote/). Pure Python: no Zenoh import, so a
third party can read the format here and a test can fuzz it without a network."""
