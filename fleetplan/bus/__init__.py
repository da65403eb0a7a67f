"""The fleet's messages over Eclipse Zenoh: key expressions, schemas, authentication, sessions.

Pure parts (keys, messages, auth) know nothing of Zenoh; `session` is the only module that opens
sockets.
"""
