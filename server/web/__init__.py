"""The browser operator page and the calibration API (`server.web.routes.router`)."""
