"""panotrack's applications: the command line and the server. Composes `pipeline`, never the reverse."""
