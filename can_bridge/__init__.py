"""DBC contract, python-can buses, nodes and software-in-the-loop over SocketCAN."""
