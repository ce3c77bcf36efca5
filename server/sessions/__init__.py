"""Sessions as the server process sees them: lifecycle, operator seat, journal, manager."""
