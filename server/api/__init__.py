"""REST API under ``/api/v1``: routes per resource in `server.api.routes`."""
