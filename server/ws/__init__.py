"""Operator WebSocket endpoint: auth, handshake, limits, and forwarding to the session worker."""
