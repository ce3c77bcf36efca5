"""Tandem's composition root: the app, REST routes, WebSocket endpoints, sessions and workers."""
