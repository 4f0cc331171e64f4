"""One module per `panotrack` sub-command; each exposes `register(subparsers)`."""
